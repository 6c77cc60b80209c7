"""What every ``bench/<name>`` script does: run ``apf_explorer.bench.<name>.main()`` as
the program ``bench/<name>`` (a UserError is one line and exit status 2,
:func:`apf_explorer.errors.run_main`), or say that env.sh was not sourced."""
import importlib
import sys


def run(name):
    prog = "bench/" + name
    try:
        module = importlib.import_module("apf_explorer.bench." + name)
        from apf_explorer.errors import run_main
    except ModuleNotFoundError as err:      # the venv and ROS are not on the path
        sys.exit("%s: error: %s: source env.sh first" % (prog, err))
    run_main(module.main, prog)
