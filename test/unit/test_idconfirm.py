"""Navigation's ArUco id confirmation: an id counts once listed in `needed` of the last
`window` frames."""
import pytest

from apf_explorer.navigation.idconfirm import IdConfirmation


def test_a_single_misread_frame_never_counts():
    c = IdConfirmation(2, 5)
    frames = [(), (577,), (), (), (), (), (), (577,), ()]
    assert [c.update(f) for f in frames] == [[]] * len(frames)
    assert c.unconfirmed() == {577: 2}


def test_a_marker_in_view_counts_at_its_second_frame_and_after():
    c = IdConfirmation(2, 5)
    out = [c.update(f) for f in [(), (8,), (8,), (8,), ()]]
    assert out == [[], [], [8], [8], []]
    assert c.unconfirmed() == {}


def test_sporadic_reads_within_the_window_count():
    c = IdConfirmation(2, 5)
    out = [c.update(f) for f in [(26,), (), (), (), (26,)]]
    assert out == [[], [], [], [], [26]]
    c.reset()
    out = [c.update(f) for f in [(26,), (), (), (), (), (26,)]]   # 5 frames apart: no
    assert out == [[]] * 6


def test_one_needed_is_the_report_s_every_read():
    c = IdConfirmation(1, 1)
    assert [c.update(f) for f in [(577,), (), (8, 26)]] == [[577], [], [8, 26]]


@pytest.mark.parametrize("needed,window", [(0, 5), (3, 2), (-1, 1)])
def test_bad_settings_are_refused(needed, window):
    with pytest.raises(ValueError):
        IdConfirmation(needed, window)
