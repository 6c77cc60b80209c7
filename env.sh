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
source "$_apf_ws/devel/setup.bash"
export VIRTUAL_ENV="$_apf_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# catkin's relay scripts run /usr/bin/python3; give it the venv's packages too.
_apf_site="$("$VIRTUAL_ENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
export PYTHONPATH="$_apf_root/src:$PYTHONPATH:$_apf_site"
unset _apf_root _apf_site _apf_ws
