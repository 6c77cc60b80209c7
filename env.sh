# Source this file to use apf_explorer by hand:   source env.sh
# It puts the catkin workspace (built by `make setup` in ~/.cache/apf_explorer) and the venv (.venv) on the
# environment, so `roslaunch apf_explorer mission.launch` and `rosrun apf_explorer ...` work.
_apf_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
# The workspace is kept outside the package tree, one per clone (see the Makefile).
_apf_ws="${XDG_CACHE_HOME:-$HOME/.cache}/apf_explorer/ws-$(printf %s "$_apf_root" | md5sum | cut -c1-12)"
if [ "$1" = "--print-ws" ]; then echo "$_apf_ws"; unset _apf_root _apf_ws; return 0 2>/dev/null || exit 0; fi
if [ ! -f "$_apf_ws/devel/setup.bash" ]; then
  echo "apf_explorer: run 'make setup' first (no $_apf_ws/devel/setup.bash)" >&2
  unset _apf_root _apf_ws
  return 1 2>/dev/null || exit 1
fi
# Loopback only unless the user chose an address before sourcing (README: across
# machines): ROS_IP and ROS_HOSTNAME 127.0.0.1 make rospy, the master and roscpp's
# TCPROS bind loopback, and the bind shim on LD_PRELOAD (apf_explorer.loopback) does it
# for roscpp's XML-RPC servers. Fails closed: without the shim nothing is set up (the
# module prints the shim's path, nothing when the user chose another address, or one
# line and status 2).
_apf_shim="$(PYTHONPATH="$_apf_root/src" /usr/bin/python3 -m apf_explorer.loopback)" || {
  unset _apf_root _apf_ws _apf_shim
  return 1 2>/dev/null || exit 1
}
source "$_apf_ws/devel/setup.bash"
if [ -z "${ROS_IP+set}${ROS_HOSTNAME+set}" ]; then
  export ROS_IP=127.0.0.1 ROS_HOSTNAME=127.0.0.1
fi
if [ -n "$_apf_shim" ]; then
  _apf_preload="$(set -f; IFS=:; for p in ${LD_PRELOAD:-}; do case "$p" in ""|*/loopback_bind_*) ;; *) printf %s: "$p" ;; esac; done)"
  export LD_PRELOAD="$_apf_preload$_apf_shim"
fi
export VIRTUAL_ENV="$_apf_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# catkin's relay scripts run /usr/bin/python3; give it the venv's packages too. No empty
# entry (an empty entry is the current folder on sys.path).
_apf_site="$("$VIRTUAL_ENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
PYTHONPATH="$(set -f; IFS=:; seen=:; for p in "$_apf_root/src" ${PYTHONPATH:-} "$_apf_site"; do
  case "$seen" in *":$p:"*) continue ;; esac
  [ -n "$p" ] && seen="$seen$p:" && printf %s: "$p"; done)"
export PYTHONPATH="${PYTHONPATH%:}"
unset _apf_root _apf_site _apf_ws _apf_shim _apf_preload
