# Source this file to use apf_explorer by hand:   source env.sh
# It puts the catkin workspace (.ws, built by `make setup`) and the venv (.venv) on the
# environment, so `roslaunch apf_explorer mission.launch` and `rosrun apf_explorer ...` work.
_apf_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -f "$_apf_root/.ws/devel/setup.bash" ]; then
  echo "apf_explorer: run 'make setup' first (no $_apf_root/.ws/devel/setup.bash)" >&2
  return 1 2>/dev/null || exit 1
fi
source "$_apf_root/.ws/devel/setup.bash"
export VIRTUAL_ENV="$_apf_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# catkin's relay scripts run /usr/bin/python3; give it the venv's packages too.
_apf_site="$("$VIRTUAL_ENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
export PYTHONPATH="$_apf_root/src:$PYTHONPATH:$_apf_site"
unset _apf_root _apf_site
