"""The demo says so, in one line on stderr, when it starts with SIGINT ignored (issue 15,
item 8): a background job of a shell has SIGINT ignored, the ignore is inherited, and
Ctrl-C would not stop the demo. Bad arguments end it before anything starts."""
import signal
import subprocess
import sys

import pytest

WARNING = "demo: warning: started with SIGINT ignored"


def _demo_stderr(sigint):
    def preexec():
        signal.signal(signal.SIGINT, sigint)
    done = subprocess.run([sys.executable, "-m", "apf_explorer.demo", "--marker-id", "x"],
                          capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL, preexec_fn=preexec)
    assert done.returncode == 2, done.stderr
    return done.stderr.splitlines()


def test_demo_started_with_sigint_ignored_says_ctrl_c_will_not_stop_it():
    lines = _demo_stderr(signal.SIG_IGN)
    assert len(lines) == 2 and lines[0].startswith(WARNING), lines
    assert "kill -TERM" in lines[0] and lines[1].startswith("demo: error: --marker-id")


@pytest.mark.parametrize("sigint", [signal.SIG_DFL, signal.default_int_handler])
def test_demo_started_with_sigint_at_its_default_says_nothing_of_it(sigint):
    lines = _demo_stderr(sigint)
    assert len(lines) == 1 and lines[0].startswith("demo: error: --marker-id"), lines
