"""apf_explorer.terminal and its users (issue 17, item 5): the progress line fits the
terminal's width, the summary table never truncates and wraps long text."""
import re
import types

import pytest

from apf_explorer import supervisor, terminal

REASON = ("found 8 in room3; at base (0.17 m from the spawn point) after 164.7 s simulated, "
          "every room visited in order")
RESULT = {"outcome": "found", "reason": REASON, "target_id": 8, "found_in_room": "room3",
          "rooms_visited": ["room1", "room2", "room3"], "sim_time_s": 164.7,
          "wall_time_s": 54.0, "path_length_m": 79.9, "local_minima": 0, "contacts": 0}


def cells(lines):
    """The value column's text of a table, joined across wrapped lines."""
    values = [re.match(r"\| .*? \| (.*) \|$", l).group(1).strip() for l in lines[1:-1]]
    return " ".join(v for v in values if v)


@pytest.mark.parametrize("width", [60, 80, 120, 200])
def test_summary_table_keeps_every_value_whole(width):
    lines = supervisor.summary_table(RESULT, width=width)
    text = cells(lines)
    assert REASON in text                                  # today: "...at base (0"
    for value in ("164.7", "54.0", "79.9", "room1, room2, room3", "room3"):
        assert value in text


@pytest.mark.parametrize("width", [60, 80, 120])
def test_summary_table_fits_the_width_and_stays_aligned(width):
    lines = supervisor.summary_table(RESULT, width=width)
    assert len({len(l) for l in lines}) == 1               # every line of the box equal
    assert max(len(l) for l in lines) <= width
    assert len(lines) > 12 if width <= 80 else True        # the reason wrapped onto lines


def test_a_short_table_is_as_narrow_as_its_values():
    lines = terminal.table([("a", "x"), ("bb", None)], width=200)
    assert lines[0] == "+-" + "-" * 2 + "-+-" + "-" * terminal.MIN_VALUE_WIDTH + "-+"
    assert "| bb | -" in lines[2]


def test_a_word_longer_than_the_column_is_broken_not_cut():
    word = "x" * 70
    lines = terminal.table([("key", word)], width=40)
    assert cells(lines).replace(" ", "") == word
    assert max(len(l) for l in lines) <= 40


def test_a_too_narrow_terminal_still_cuts_nothing():
    lines = terminal.table([("a long key name", REASON)], width=10)
    assert cells(lines) == REASON                          # the column kept at its minimum


@pytest.mark.parametrize("width", [40, 80, 121, 200])
def test_progress_line_fits_one_column_less_than_the_width(width):
    status = "[mission] exploring room=room2: turning on the spot, step 3 of 5 " * 2
    figures = "t=  123.4 s  RTF 2.95  driven   45.6 m  contacts 0"
    line = terminal.progress_line(status, figures, width)
    assert len(line) <= width - 1
    if width > len(figures) + 10:
        assert line.endswith(figures)                      # the figures kept whole
        shortened = len(status) + 2 + len(figures) > width - 1
        assert ("..." in line) == shortened                # the status shortened if needed


def test_progress_line_short_enough_is_unchanged():
    assert terminal.progress_line("[mission] done", "t=1.0 s", 80) == "[mission] done  t=1.0 s"


def test_terminal_width_follows_columns(monkeypatch):
    monkeypatch.setenv("COLUMNS", "57")
    assert terminal.terminal_width() == 57


def _supervisor(tty):
    sup = supervisor.Supervisor.__new__(supervisor.Supervisor)
    sup.__dict__.update(status="exploring room=room2: " + "a long detail " * 10,
                        distance=12.0, rtf=2.5, contacts=0, tty=tty,
                        _lock=supervisor.threading.Lock(),
                        rospy=types.SimpleNamespace(get_time=lambda: 33.3))
    return sup


def test_supervisor_progress_fits_the_terminal_on_a_tty(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    line = _supervisor(tty=True)._progress()
    assert len(line) <= 79 and line.endswith("contacts 0") and "t=   33.3 s" in line


def test_supervisor_progress_is_whole_when_not_a_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    sup = _supervisor(tty=False)
    line = sup._progress()
    assert sup.status in line and len(line) > 80
