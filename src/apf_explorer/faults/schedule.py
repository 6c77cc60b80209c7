"""Fault schedules: what goes wrong, and when, in simulated time (rospy-free).

A schedule is a YAML file holding a list of entries, either at the top level or under
the key ``faults``::

    faults:
      - {kind: scan_loss, start: 20.0, duration: 3.0}          # /scan silent 20..23 s
      - {kind: odom_loss, start: 40.0, duration: 3.0}          # /odom and its tf silent
      - {kind: lidar_noise, start: 0.0, duration: 60.0, sd: 0.05}   # [m] range noise sd
      - {kind: imu_drift, start: 10.0, duration: 30.0, rate: 0.002} # [rad/s] yaw drift
      - {kind: wheel_slip, start: 30.0, duration: 1.0, wheel: left, friction: 0.05}
      - {kind: kill_node, start: 50.0, node: /odometry, signal: KILL}
      - {kind: reset_simulation, start: 60.0}                  # time jumps back to 0

Times are simulated seconds (``start`` >= 0, ``duration`` > 0). Windows (every kind but
the last two) hold on ``start <= t < start + duration`` of the simulated clock, so after a
``/gazebo/reset_simulation`` they apply again on the new time line; the one-shot events
(``kill_node``, ``reset_simulation``) fire once per injector run. Two windows of the same
kind (same wheel for ``wheel_slip``) must not overlap.

Who applies what (apf_explorer.faults.node distributes the schedule on the latched topic
``faults/schedule`` as JSON of :meth:`Schedule.to_json`):

- ``scan_loss``, ``lidar_noise``, ``imu_drift``, ``wheel_slip``: the simulator
  (apf_explorer.sim.faults); ``lidar_noise`` replaces the lidar's noise sd for the window,
  ``imu_drift`` makes the reported yaw (and the gyro's z) drift at ``rate`` during the
  window, the yaw error reached at its end stays; ``wheel_slip`` sets the lateral
  friction coefficient of ``wheel`` (left, right or both; nominal 1.0) to ``friction``
  (default 0.05), so the wheel spins without moving the robot as commanded;
- ``odom_loss``: the odometry node keeps integrating but publishes neither ``odom``
  nor its tf during the window;
- ``kill_node``, ``reset_simulation``: the fault_injector node itself (``signal`` KILL,
  TERM or INT, default KILL).

A bad entry is a :class:`ScheduleError` (a UserError): one line naming the file, the
entry (1-based) and what is accepted.
"""
import json
import math
import re

from apf_explorer.errors import UserError

WINDOW_KINDS = ('scan_loss', 'odom_loss', 'lidar_noise', 'imu_drift', 'wheel_slip')
EVENT_KINDS = ('kill_node', 'reset_simulation')
KINDS = WINDOW_KINDS + EVENT_KINDS
SIM_KINDS = ('scan_loss', 'lidar_noise', 'imu_drift', 'wheel_slip')
ODOMETRY_KINDS = ('odom_loss',)
WHEELS = ('left', 'right', 'both')
SIGNALS = ('KILL', 'TERM', 'INT')
DEFAULT_SLIP_FRICTION = 0.05
MAX_TIME = 1.0e6            # [s] beyond any mission: keeps the arithmetic finite

# kind -> {option: (required, default)}; start (and duration for windows) come on top
_OPTIONS = {
    'scan_loss': {},
    'odom_loss': {},
    'lidar_noise': {'sd': (True, None)},
    'imu_drift': {'rate': (True, None)},
    'wheel_slip': {'wheel': (False, 'left'), 'friction': (False, DEFAULT_SLIP_FRICTION)},
    'kill_node': {'node': (True, None), 'signal': (False, 'KILL')},
    'reset_simulation': {},
}
_NODE_NAME = re.compile(r'^/[A-Za-z][A-Za-z0-9_/]*$')


class ScheduleError(UserError):
    """A fault schedule the injector cannot accept."""


class Fault(object):
    """One entry: ``kind``, ``start`` [s], ``duration`` [s] (None for events), ``options``
    (dict of the kind's options, defaults filled in), ``index`` (1-based in its file)."""

    __slots__ = ('kind', 'start', 'duration', 'options', 'index')

    def __init__(self, kind, start, duration=None, options=None, index=0):
        self.kind, self.start, self.duration = kind, float(start), duration
        self.options = dict(options or {})
        self.index = index

    @property
    def is_window(self):
        return self.kind in WINDOW_KINDS

    @property
    def end(self):
        """End of the window [s] (exclusive); the start for an event."""
        return self.start + (self.duration or 0.0)

    def active(self, t):
        """True while the window holds at simulated time ``t`` [s]."""
        return self.duration is not None and self.start <= t < self.end

    def label(self):
        return '%s#%d' % (self.kind, self.index)

    def describe(self):
        opts = ''.join(', %s=%s' % kv for kv in sorted(self.options.items()))
        if self.is_window:
            return '%s (%.3f..%.3f s%s)' % (self.label(), self.start, self.end, opts)
        return '%s (at %.3f s%s)' % (self.label(), self.start, opts)

    def to_dict(self):
        d = {'kind': self.kind, 'start': self.start}
        if self.duration is not None:
            d['duration'] = self.duration
        d.update(self.options)
        return d

    def __repr__(self):
        return 'Fault(%s)' % self.describe()


class Schedule(object):
    """The checked entries of a schedule, in file order."""

    def __init__(self, faults=(), source='schedule'):
        self.faults = list(faults)
        self.source = source

    def __len__(self):
        return len(self.faults)

    def of(self, kinds):
        """The entries whose kind is in ``kinds`` (a kind name or a sequence of them)."""
        kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
        return [f for f in self.faults if f.kind in kinds]

    def windows(self):
        return [f for f in self.faults if f.is_window]

    def events(self):
        return sorted((f for f in self.faults if not f.is_window),
                      key=lambda f: (f.start, f.index))

    def active(self, t, kinds=KINDS):
        """The windows of ``kinds`` that hold at simulated time ``t`` [s]."""
        return [f for f in self.of(kinds) if f.active(t)]

    def to_json(self):
        """Text for the ``faults/schedule`` topic (entries keep their file index)."""
        return json.dumps({'source': self.source,
                           'faults': [dict(f.to_dict(), index=f.index) for f in self.faults]})

    @classmethod
    def from_json(cls, text):
        """Inverse of :meth:`to_json`; entries are checked again (ScheduleError)."""
        try:
            data = json.loads(text)
            entries = data['faults']
            source = str(data.get('source', 'faults/schedule'))
        except (ValueError, TypeError, KeyError) as err:
            raise ScheduleError("faults/schedule: not a schedule message (%s)" % err)
        if not isinstance(entries, list):
            raise ScheduleError("faults/schedule: 'faults' is not a list")
        faults = []
        for i, entry in enumerate(entries, 1):
            if isinstance(entry, dict):
                entry = dict(entry)
                index = entry.pop('index', i)
            else:
                index = i
            if isinstance(index, bool) or not isinstance(index, int) or index < 1:
                raise ScheduleError("faults/schedule: entry %d: index=%r: expected an integer "
                                    ">= 1" % (i, index))
            faults.append(parse_entry(entry, index, source))
        _check_overlaps(faults, source)
        return cls(faults, source)


def _number(source, index, entry, key, value, minimum=None, strict=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScheduleError("%s: entry %d (%s): %s=%r: expected a finite number"
                            % (source, index, _short(entry), key, value))
    value = float(value)
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        raise ScheduleError("%s: entry %d (%s): %s=%r: expected a number %s %g"
                            % (source, index, _short(entry), key, value,
                               '>' if strict else '>=', minimum))
    if abs(value) > MAX_TIME:
        raise ScheduleError("%s: entry %d (%s): %s=%r: expected at most %g"
                            % (source, index, _short(entry), key, value, MAX_TIME))
    return value


def _short(entry, limit=70):
    if isinstance(entry, dict):
        text = '{%s}' % ', '.join('%s: %s' % (k, entry[k]) for k in entry)
    else:
        text = repr(entry)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def parse_entry(entry, index, source='schedule'):
    """One checked :class:`Fault` from a mapping such as {kind: scan_loss, start: 20,
    duration: 3}; ``index`` (1-based) and ``source`` name it in errors."""
    if not isinstance(entry, dict):
        raise ScheduleError("%s: entry %d (%s): expected a mapping such as {kind: scan_loss, "
                            "start: 20.0, duration: 3.0}" % (source, index, _short(entry)))
    kind = entry.get('kind')
    if kind not in KINDS:
        raise ScheduleError("%s: entry %d (%s): kind=%r: expected one of %s"
                            % (source, index, _short(entry), kind, ', '.join(KINDS)))
    options = _OPTIONS[kind]
    allowed = {'kind', 'start'} | set(options)
    if kind in WINDOW_KINDS:
        allowed.add('duration')
    unknown = sorted(str(k) for k in entry if k not in allowed)
    if unknown:
        raise ScheduleError("%s: entry %d (%s): unknown key %s: %s takes %s"
                            % (source, index, _short(entry), unknown[0], kind,
                               ', '.join(sorted(allowed))))
    if 'start' not in entry:
        raise ScheduleError("%s: entry %d (%s): missing start [s simulated]"
                            % (source, index, _short(entry)))
    start = _number(source, index, entry, 'start', entry['start'], minimum=0.0)
    duration = None
    if kind in WINDOW_KINDS:
        if 'duration' not in entry:
            raise ScheduleError("%s: entry %d (%s): missing duration [s simulated] (> 0)"
                                % (source, index, _short(entry)))
        duration = _number(source, index, entry, 'duration', entry['duration'], minimum=0.0,
                           strict=True)
    opts = {}
    for key, (required, default) in options.items():
        if key not in entry:
            if required:
                raise ScheduleError("%s: entry %d (%s): %s needs %s"
                                    % (source, index, _short(entry), kind, key))
            opts[key] = default
            continue
        value = entry[key]
        if key == 'sd':
            value = _number(source, index, entry, key, value, minimum=0.0)
        elif key == 'rate':
            value = _number(source, index, entry, key, value)
            if abs(value) > 1.0:
                raise ScheduleError("%s: entry %d (%s): rate=%r: expected |rate| <= 1 rad/s"
                                    % (source, index, _short(entry), value))
        elif key == 'friction':
            value = _number(source, index, entry, key, value, minimum=0.0)
        elif key == 'wheel':
            if value not in WHEELS:
                raise ScheduleError("%s: entry %d (%s): wheel=%r: expected one of %s"
                                    % (source, index, _short(entry), value, ', '.join(WHEELS)))
        elif key == 'signal':
            value = str(value).upper().replace('SIG', '', 1) if isinstance(value, str) else value
            if value not in SIGNALS:
                raise ScheduleError("%s: entry %d (%s): signal=%r: expected one of %s"
                                    % (source, index, _short(entry), entry[key],
                                       ', '.join(SIGNALS)))
        elif key == 'node':
            if not (isinstance(value, str) and _NODE_NAME.match(value)) or value.endswith('/'):
                raise ScheduleError("%s: entry %d (%s): node=%r: expected a global node name "
                                    "such as /odometry or /mobile_navigation_node"
                                    % (source, index, _short(entry), value))
        opts[key] = value
    return Fault(kind, start, duration, opts, index)


def _check_overlaps(faults, source):
    windows = [f for f in faults if f.is_window]
    for i, a in enumerate(windows):
        for b in windows[i + 1:]:
            if a.kind != b.kind:
                continue
            if a.kind == 'wheel_slip' and 'both' not in (a.options['wheel'], b.options['wheel']) \
                    and a.options['wheel'] != b.options['wheel']:
                continue
            if a.start < b.end and b.start < a.end:
                raise ScheduleError("%s: entry %d (%s %.3f..%.3f s) overlaps entry %d (%.3f..%.3f "
                                    "s): windows of one kind must not overlap"
                                    % (source, b.index, b.kind, b.start, b.end, a.index,
                                       a.start, a.end))


def parse(data, source='schedule'):
    """A :class:`Schedule` from loaded YAML (a list of entries, or {faults: [...]})."""
    if data is None:
        data = []
    if isinstance(data, dict):
        extra = sorted(str(k) for k in data if k != 'faults')
        if extra:
            raise ScheduleError("%s: unknown top-level key %s: expected a list of entries or "
                                "a mapping with only 'faults'" % (source, extra[0]))
        data = data.get('faults') or []
    if not isinstance(data, list):
        raise ScheduleError("%s: expected a list of fault entries (or 'faults: [...]'), got "
                            "%s" % (source, type(data).__name__))
    faults = [parse_entry(entry, i, source) for i, entry in enumerate(data, 1)]
    _check_overlaps(faults, source)
    return Schedule(faults, source)


def parse_text(text, source='schedule'):
    """A :class:`Schedule` from YAML text (ScheduleError on a YAML syntax error)."""
    import yaml
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = ' at line %d' % (mark.line + 1) if mark is not None else ''
        problem = getattr(err, 'problem', None) or str(err).splitlines()[0]
        raise ScheduleError("%s: not valid YAML%s: %s" % (source, where, problem))
    return parse(data, source)


def load(path):
    """A :class:`Schedule` from the YAML file ``path`` (ScheduleError naming it)."""
    try:
        with open(path) as fh:
            text = fh.read()
    except OSError as err:
        raise ScheduleError("%s: cannot read the fault schedule: %s" % (path, err.strerror or err))
    return parse_text(text, path)
