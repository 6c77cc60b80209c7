"""User-facing errors and the one-line exit used by every node and tool."""
import os
import sys


class UserError(Exception):
    """An error caused by the user's input: printed as one line, exit status 2."""


def run_main(main, prog):
    """Run ``main()``; turn a UserError into one line on stderr and exit status 2.

    KeyboardInterrupt exits 130 quietly. Other exceptions are real bugs and keep their
    traceback.
    """
    try:
        status = main()
    except UserError as err:
        sys.stderr.write("%s: error: %s\n" % (prog, err))
        sys.exit(2)
    except ConnectionRefusedError:
        sys.stderr.write("%s: error: cannot reach the ROS master at %s (is roscore running?)\n"
                         % (prog, os.environ.get("ROS_MASTER_URI", "http://localhost:11311")))
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(status or 0)
