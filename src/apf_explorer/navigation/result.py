"""The mission's result record: what the navigation node publishes on ``mission/result``
(std_msgs/String, latched JSON, once, at the end) and writes to ``~result_file``, and
what the mission supervisor reads to learn the outcome (never the status line, which
is for people).

:class:`MissionResult` is the record the mission fills; :data:`FIELDS` its schema (name,
JSON type, meaning), checked by :func:`parse` on the reading side. The node adds
``refused_inputs``, ``unconfirmed_ids`` ({id: frames} read but never confirmed:
:mod:`apf_explorer.navigation.idconfirm`), ``input_stops`` and ``input_waits``; the
supervisor adds
``contacts``, ``run_dir`` and, when it ended the mission itself, ``failed_node``: extra
keys are kept as they are.
"""
import json
from dataclasses import dataclass, field
from typing import Dict, List, Optional

#: The outcomes of a mission; found and not_found are a success (exit status 0).
OUTCOMES = ('found', 'not_found', 'aborted')

_NUMBER = (int, float)
_NONE = type(None)

#: name -> (accepted JSON types, meaning); every key of :class:`MissionResult`.
FIELDS = {
    'target_id': ((int, _NONE), "the marker id searched for"),
    'outcome': ((str, _NONE), "found | not_found | aborted (None: still running)"),
    'reason': ((str,), "one line: why the mission ended so"),
    'found_in_room': ((str, _NONE), "the room the target was read in (None: transit, home, not found)"),
    'rooms_visited': ((list,), "rooms arrived at, in order"),
    'rooms_entered': ((list,), "[{t, room}] the same with the simulated time [s] of arrival"),
    'ids_seen': ((list,), "marker ids read, in order of first reading"),
    'sim_time_s': (_NUMBER + (_NONE,), "[s] simulated, start to end"),
    'wall_time_s': (_NUMBER + (_NONE,), "[s] wall clock, start to end"),
    'path_length_m': (_NUMBER, "[m] driven, by odometry"),
    'local_minima': ((int,), "local minima met"),
    'escapes': ((dict,), "{bracket, random, global}: how the minima were answered"),
    'plans': ((list,), "[{t, status, length_m, ms}] global plans (issue 14)"),
    'minima': ((list,), "[{t, x, y, trigger, escape}] the local minima"),
}

#: What a reader needs at the least.
REQUIRED = ('outcome',)


@dataclass
class MissionResult:
    target_id: Optional[int]
    outcome: Optional[str]
    reason: str
    found_in_room: Optional[str]
    rooms_visited: List[str]
    ids_seen: List[int]
    sim_time_s: Optional[float]
    wall_time_s: Optional[float]
    path_length_m: float
    local_minima: int
    escapes: Dict[str, int]
    plans: List[dict] = field(default_factory=list)
    minima: List[dict] = field(default_factory=list)
    rooms_entered: List[dict] = field(default_factory=list)

    def to_dict(self):
        """The JSON-ready record, keys in :data:`FIELDS`' order."""
        return {name: getattr(self, name) for name in FIELDS}


class ResultError(ValueError):
    """A result record that does not follow :data:`FIELDS`."""


def check(record):
    """``record`` (a dict) if it follows the schema; ResultError (one line) otherwise.
    Keys of :data:`REQUIRED` must be there, the other keys of :data:`FIELDS` may be
    missing (a supervisor's own record of a mission it ended has only some)."""
    if not isinstance(record, dict):
        raise ResultError("mission result: expected a JSON object, got %s"
                          % type(record).__name__)
    for name in REQUIRED:
        if name not in record:
            raise ResultError("mission result: no %r" % name)
    for name, (types, _) in FIELDS.items():
        if name in record and (not isinstance(record[name], types)
                               or isinstance(record[name], bool)):
            raise ResultError("mission result: %s=%r: expected %s"
                              % (name, record[name], " or ".join(
                                  'null' if t is _NONE else t.__name__ for t in types)))
    if record['outcome'] not in OUTCOMES:
        raise ResultError("mission result: outcome=%r: expected one of %s"
                          % (record['outcome'], ", ".join(OUTCOMES)))
    return record


def dumps(record):
    """The JSON text of ``record``, checked first (what the navigation node publishes)."""
    return json.dumps(check(record))


def parse(text):
    """The record in ``text`` (the JSON of mission/result), checked."""
    try:
        record = json.loads(text)
    except ValueError as err:
        raise ResultError("mission result: not JSON (%s)" % err)
    return check(record)
