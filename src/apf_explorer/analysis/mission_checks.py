"""The checks of a finished mission on ground truth (issue 15), one rule for bench/mission
(:mod:`apf_explorer.bench.mission`) and the Monte-Carlo run
(:mod:`apf_explorer.bench.montecarlo`):

- **outcome**: what the world says the mission should end with
  (:func:`apf_explorer.bench.runner.expected_outcome`: ``found`` for a marker of the
  world, ``not_found`` for an id in no room);
- **room**: a ``found`` marker found in its own room;
- **home**: the robot's last ground-truth position (the bag's /ground_truth/odom, the
  simulator's p3d) within :data:`HOME_TOLERANCE` of the base;
- **contacts**: the larger of the supervisor's count (result.json) and the bag's
  (/sim/contacts, the simulator's running count, recorded by config/record.yaml), at
  most :data:`CONTACT_LIMIT`; unknown when neither is there (a failure: a supervisor
  whose subscription never connected says 0).

A run passes when every check does; one that cannot be made (no bag, no result) fails.
Rospy-free (the bag is read with rosbags, :mod:`.bag`); tested by
test/unit/test_mission_checks.py.
"""
import math
import os
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from apf_explorer.errors import UserError
from apf_explorer.jsonio import read_json

HOME_TOLERANCE = 0.5          # [m] issue 15 (issue 9's base tolerance)
CONTACT_LIMIT = 0             # contacts allowed in a mission (issue 5)
GT_TOPIC, CONTACTS_TOPIC, STATUS_TOPIC = "/ground_truth/odom", "/sim/contacts", "/mission/status"
BAG_NAME = "mission.bag"      # mission.launch's bag in the run folder
CHECKS = ("outcome", "room", "home", "contacts")


@dataclass
class Track:
    """Ground truth of a run: times [s simulated], positions [m], yaw [rad] (if read)."""
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: Optional[np.ndarray] = None

    @property
    def final(self):
        return (float(self.x[-1]), float(self.y[-1])) if len(self.t) else None

    def poses(self):
        """(N x 3) x, y, yaw; None without yaw."""
        if self.yaw is None:
            return None
        return np.column_stack((self.x, self.y, self.yaw))


@dataclass
class BagTruth:
    """What a run's bag says on ground truth: the track, the largest /sim/contacts count,
    the /mission/status changes [(t, line)], and why something is missing."""
    track: Optional[Track] = None
    contacts: Optional[int] = None
    statuses: List[Tuple[float, str]] = field(default_factory=list)
    note: Optional[str] = None


def bag_of(run_dir, result=None):
    """The run's bag: result.json's ``bag`` when it names one, else run_dir/mission.bag."""
    named = (result or {}).get("bag") if isinstance(result, dict) else None
    return named if isinstance(named, str) and named else os.path.join(run_dir, BAG_NAME)


def read_bag_truth(bag_path):
    """:class:`BagTruth` of a bag; its ``note`` says what is missing (no crash)."""
    if not os.path.exists(bag_path):
        return BagTruth(note="no bag (%s)" % bag_path)
    from apf_explorer.analysis.bag import read_bag
    try:
        bag = read_bag(bag_path, [GT_TOPIC, CONTACTS_TOPIC, STATUS_TOPIC])
    except UserError as err:
        return BagTruth(note="bag unreadable: %s" % str(err).splitlines()[0])
    out = BagTruth()
    gt = bag.get(GT_TOPIC)
    if gt is not None and "x" in gt.fields and len(gt.t):
        out.track = Track(gt.t, gt["x"], gt["y"], gt.fields.get("yaw"))
    c = bag.get(CONTACTS_TOPIC)
    if c is not None and "data" in c.fields and len(c["data"]):
        out.contacts = int(np.max(c["data"]))
    s = bag.get(STATUS_TOPIC)
    if s is not None and "data" in s.fields:
        last = None
        for t, line in zip(s.t, s["data"]):
            if line != last:
                out.statuses.append((float(t), str(line)))
                last = line
    missing = [name for name, v in ((GT_TOPIC, out.track), (CONTACTS_TOPIC, out.contacts))
               if v is None]
    if missing:
        out.note = "not in the bag: %s" % ", ".join(missing)
    return out


def world_base(world_path, default=None):
    """The mission's base [m] in ``world_path``: its mission file's (NAME.mission.yaml,
    :mod:`apf_explorer.worlds.mission`), else the generator's metadata beside a world
    generated before worlds had mission files, else ``default``; a UserError when none
    tells."""
    from apf_explorer.worlds.generator import metadata_path
    from apf_explorer.worlds.mission import find_mission, mission_of
    mission = find_mission(world_path) if world_path else None
    if mission is not None:
        return tuple(mission.base)
    meta = read_json(metadata_path(world_path)) if world_path else None
    if isinstance(meta, dict) and _pair(meta.get("base")):
        return tuple(float(v) for v in meta["base"])
    if default is not None:
        return tuple(default)
    return tuple(mission_of(world_path or "(no world)").base)     # its one-line error


def _pair(v):
    return (isinstance(v, (list, tuple)) and len(v) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                    and math.isfinite(x) for x in v))


def _count(v):
    return int(v) if isinstance(v, (int, float)) and not isinstance(v, bool) \
        and math.isfinite(v) and v >= 0 else None


@dataclass
class MissionCheck:
    """The four checks of one run: what was measured and, per check, the failure text
    (absent: passed)."""
    outcome: Optional[str]
    room: Optional[str]
    home_m: Optional[float]
    final_xy: Optional[Tuple[float, float]]
    contacts: Optional[int]            # the larger of the two counts
    contacts_supervisor: Optional[int]
    contacts_bag: Optional[int]
    failed: dict = field(default_factory=dict)     # check name -> why

    @property
    def ok(self):
        return not self.failed

    def passed(self, name):
        return name not in self.failed

    def failures(self):
        return [self.failed[k] for k in CHECKS if k in self.failed]

    def as_dict(self):
        return {"outcome": self.outcome, "room": self.room, "home_m": self.home_m,
                "final_xy": self.final_xy, "contacts": self.contacts,
                "contacts_supervisor": self.contacts_supervisor,
                "contacts_bag": self.contacts_bag,
                "checks": {k: k not in self.failed for k in CHECKS},
                "failures": self.failures(), "ok": self.ok}


def check_mission(expected, expected_room, result, track, base, contacts_bag,
                  home_tolerance=HOME_TOLERANCE, contact_limit=CONTACT_LIMIT):
    """:class:`MissionCheck` of a run. ``expected``: 'found' / 'not_found' / None (the
    world's rooms unknown: outcome and room not judged, not failed); ``result``: the
    run's result.json (None: missing); ``track``: its ground truth (None: no bag);
    ``base``: (x, y) [m]; ``contacts_bag``: the bag's largest /sim/contacts count."""
    result = result if isinstance(result, dict) else {}
    outcome, room = result.get("outcome"), result.get("found_in_room")
    failed = {}
    if not result:
        failed["outcome"] = "no result.json"
    elif expected is not None and outcome != expected:
        reason = result.get("reason")
        failed["outcome"] = "outcome %s, expected %s%s" % (outcome, expected,
                                                           " (%s)" % reason if reason else "")
    if expected == "found" and outcome == "found" and room != expected_room:
        failed["room"] = "found in %s, the marker is in %s" % (room, expected_room)
    elif expected == "found" and outcome != "found":
        failed["room"] = "not found, the marker is in %s" % expected_room
    home = final = None
    if track is None or not len(track.t):
        failed["home"] = "no ground truth (no bag)"
    else:
        fx, fy = track.final
        final = (round(fx, 3), round(fy, 3))
        home = round(math.hypot(fx - base[0], fy - base[1]), 3)
        if not home <= home_tolerance:
            failed["home"] = "ended %.2f m from the base (ground truth; limit %.2f m)" % (
                home, home_tolerance)
    sup, bag = _count(result.get("contacts")), _count(contacts_bag)
    counts = [c for c in (sup, bag) if c is not None]
    contacts = max(counts) if counts else None
    if contacts is None:
        failed["contacts"] = "contacts unknown (neither result.json nor the bag has them)"
    elif contacts > contact_limit:
        failed["contacts"] = "%d contact(s) (supervisor %s, bag %s)" % (
            contacts, "-" if sup is None else sup, "-" if bag is None else bag)
    return MissionCheck(outcome, room, home, final, contacts, sup, bag, failed)


def row_fields(check):
    """The fields a benchmark's row (dict, JSON) keeps of a :class:`MissionCheck`."""
    return {"contacts": check.contacts, "contacts_supervisor": check.contacts_supervisor,
            "contacts_bag": check.contacts_bag,
            "final_xy": list(check.final_xy) if check.final_xy else None,
            "home_m": check.home_m, "checks": {k: check.passed(k) for k in CHECKS},
            "check_failures": check.failures()}


def marked(row, name, text):
    """A table cell: ``text``, with ' !' when the row failed the check ``name`` (rows of
    older result files, without ``checks``, are shown as they are)."""
    return text if (row.get("checks") or {}).get(name, True) else text + " !"


def contacts_cell(row):
    """'0 (0/0)': the count taken, then the supervisor's / the bag's ('-': not there)."""
    if row.get("contacts") is None:
        return "?"
    if "contacts_supervisor" not in row:          # a row from before issue 15
        return str(row["contacts"])

    def part(v):
        return "-" if v is None else str(v)
    return "%d (%s/%s)" % (row["contacts"], part(row.get("contacts_supervisor")),
                           part(row.get("contacts_bag")))
