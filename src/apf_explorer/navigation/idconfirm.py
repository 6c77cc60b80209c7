"""Which ArUco ids the mission acts on: an id counts once the detector has listed it in
``needed`` of the last ``window`` frames (one ``markers_list`` per camera frame, empty
when nothing is read). A single misread frame, a far or small marker decoded as a
neighbouring id of the dictionary, does not end a room or the search; a marker in view
is listed frame after frame and counts one frame later. ``needed`` 1 is the report's
behaviour: every id as soon as it is read. rospy-free.
"""
import collections


class IdConfirmation:
    def __init__(self, needed=2, window=5):
        needed, window = int(needed), int(window)
        if not 1 <= needed <= window:
            raise ValueError("expected 1 <= needed <= window, got needed=%d, window=%d"
                             % (needed, window))
        self.needed, self.window = needed, window
        self._frames = collections.deque(maxlen=window)
        self.confirmed = set()      # ids that have counted since the last reset
        self.dismissed = {}         # id -> frames it was read in without counting (so far)

    def update(self, ids):
        """One frame's ids; returns the ids that count in this frame (sorted): those
        listed in at least ``needed`` of the last ``window`` frames, this one included."""
        frame = frozenset(int(i) for i in ids)
        self._frames.append(frame)
        out = []
        for mid in sorted(frame):
            if sum(mid in f for f in self._frames) >= self.needed:
                out.append(mid)
                self.confirmed.add(mid)
                self.dismissed.pop(mid, None)
            elif mid not in self.confirmed:
                self.dismissed[mid] = self.dismissed.get(mid, 0) + 1
        return out

    def unconfirmed(self):
        """{id: frames} of the ids read that never counted (misreads, or a marker only
        glimpsed), for the record."""
        return {m: n for m, n in self.dismissed.items() if m not in self.confirmed}

    def reset(self):
        self._frames.clear()
        self.confirmed.clear()
        self.dismissed.clear()
