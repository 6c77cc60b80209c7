"""Mission supervisor's ROS-free parts: run folder name, record topic list, summary table,
and the outcome recovered from the navigation's last status line."""
import os
import types

import pytest

from apf_explorer import supervisor
from apf_explorer.errors import UserError

RECORD_YAML = os.path.join(os.path.dirname(__file__), "..", "..", "config", "record.yaml")


def test_default_run_dir_is_dated_under_runs():
    path = supervisor.default_run_dir(now=0)
    assert os.path.basename(os.path.dirname(path)) == "runs"
    assert len(os.path.basename(path)) == len("19700101-000000")


def test_record_topics_checked(tmp_path):
    topics = supervisor.checked_record_topics(RECORD_YAML)
    assert "/odom" in topics and "/ground_truth/odom" in topics
    assert "/camera/rgb/image_raw" not in topics
    assert "/camera/rgb/image_raw" in supervisor.checked_record_topics(RECORD_YAML, images=True)
    bad = tmp_path / "bad.yaml"
    bad.write_text("topics: [odom]\n")
    with pytest.raises(UserError, match="absolute topic names"):
        supervisor.checked_record_topics(str(bad))


def test_summary_table_lists_the_key_figures():
    lines = supervisor.summary_table({"outcome": "found", "target_id": 8, "sim_time_s": 166.9,
                                      "local_minima": 0, "contacts": 0})
    text = "\n".join(lines)
    assert "found" in text and "166.9" in text and "contacts" in text
    assert len({len(line) for line in lines}) == 1        # an aligned table


@pytest.mark.parametrize("status,outcome", [
    ("done room=room3: found 8 in room3, back at base", "found"),
    ("done room=-: 99 not found in any room, back at base", "not_found"),
    ("done room=room2: aborted: time limit of 900 s (simulated) reached", "aborted"),
    ("transit room=room1: going to room1 (7.80, -2.50)", "aborted"),
])
def test_outcome_from_the_last_status(tmp_path, status, outcome):
    sup = supervisor.Supervisor.__new__(supervisor.Supervisor)
    sup.run_dir = str(tmp_path)
    sup.status = status
    sup._lock = __import__("threading").Lock()
    sup.rospy = types.SimpleNamespace(get_time=lambda: 12.5)
    assert sup._result_from_navigation("gone")["outcome"] == outcome
    (tmp_path / "navigation_result.json").write_text('{"outcome": "found", "sim_time_s": 3}')
    assert sup._result_from_navigation("gone") == {"outcome": "found", "sim_time_s": 3}
