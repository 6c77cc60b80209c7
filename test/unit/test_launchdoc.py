"""docs/launch.md and the README's launch table against the launch files (issue 17, item
6): the page is what the launch files give; every launch file has a README row that
names each of its arguments (config:= once for all, above the table) and no argument it
does not have."""
import os
import re

from apf_explorer import launchdoc

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _readme_rows():
    text = open(os.path.join(ROOT, "README.md")).read()
    section = text[text.index("### Launch files and arguments"):text.index("### Topics")]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"\| `([a-z_]+\.launch)` \|[^|]*\|(.*)\|\s*$", line)
        if m:
            rows[m.group(1)] = set(re.findall(r"`([a-z_]+)`", m.group(2)))
    return section, rows


def test_docs_launch_md_is_up_to_date():
    assert launchdoc.main(["--check"]) == 0


def test_the_readme_table_names_every_argument_of_every_launch_file_and_no_other():
    section, rows = _readme_rows()
    assert "`config:=" in section and "docs/launch.md" in section
    files = launchdoc.launch_files()
    assert {os.path.basename(f) for f in files} == set(rows)
    for path in files:
        name = os.path.basename(path)
        args = {a for a, _, _ in launchdoc.launch_args(path)} - {"config"}
        words = rows[name]
        assert args <= words, (name, "missing from the README", sorted(args - words))
        # backticked words of a row that look like arguments must be arguments
        stale = {w for w in words if re.fullmatch(r"[a-z]+(_[a-z]+)*", w)} - args
        assert not stale - _NOT_ARGS, (name, "not an argument", sorted(stale - _NOT_ARGS))


# words a row quotes that are values or topics, not argument names
_NOT_ARGS = {"imu", "passive", "ask", "default", "report", "true", "false", "rates"}


def test_launch_args_reads_defaults_and_docs(tmp_path):
    (tmp_path / "a.launch").write_text(
        '<launch>\n  <arg name="speed" default="1.5" doc="how  fast\n   [m/s]"/>\n'
        '  <arg name="fixed" value="2"/>\n  <group><arg name="inner" default="x"/></group>\n'
        '</launch>\n')
    assert launchdoc.launch_args(str(tmp_path / "a.launch")) == [("speed", "1.5",
                                                                  "how fast [m/s]")]
    text = launchdoc.markdown(str(tmp_path))
    assert "| `speed` | `1.5` | how fast [m/s] |" in text


def test_a_stale_page_is_reported(tmp_path, capsys):
    stale = tmp_path / "launch.md"
    stale.write_text("old\n")
    assert launchdoc.main(["--check", "--out", str(stale)]) == 1
    assert "not up to date" in capsys.readouterr().err
    assert launchdoc.main(["--markdown", "--out", str(stale)]) == 0
    assert launchdoc.main(["--check", "--out", str(stale)]) == 0
