"""Fixtures shared by the unit tests: a fake ROS master (:func:`master`) and the robot's
xacro (:func:`robot_xacro`). Helpers that are not fixtures live in modules of their own
(bagtools, mapworld, navconfig, kinematic_world)."""
import os
import socket
import sys
import types

import pytest

XACRO = os.path.join(os.path.dirname(__file__), "..", "..", "urdf", "robot.urdf.xacro")


@pytest.fixture(scope="session")
def robot_xacro():
    """The path of urdf/robot.urdf.xacro."""
    return XACRO


class FakeMaster:
    """rosgraph.Master over a shared dict: setParam/getParam of slash-separated names
    (a namespace reads as a dict, as on the real parameter server)."""
    store = {}
    online = True
    calls = []

    def __init__(self, caller_id, master_uri=None):
        self.caller_id, self.uri = caller_id, master_uri

    def _check(self, what):
        FakeMaster.calls.append((what, self.caller_id, self.uri, socket.getdefaulttimeout()))
        if not FakeMaster.online:
            raise ConnectionRefusedError(111, "Connection refused")

    def setParam(self, key, value):
        self._check("set")
        parts = key.strip("/").split("/")
        node = FakeMaster.store
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value

    def getParam(self, key):
        self._check("get")
        node = FakeMaster.store
        for p in key.strip("/").split("/"):
            if not isinstance(node, dict) or p not in node:
                raise KeyError(key)          # the real one: rosgraph.MasterError
            node = node[p]
        return node


@pytest.fixture
def master(monkeypatch):
    """A fake ``rosgraph`` module (the real one is not needed: ROS-free)."""
    FakeMaster.store, FakeMaster.online, FakeMaster.calls = {}, True, []
    monkeypatch.setitem(sys.modules, "rosgraph", types.SimpleNamespace(Master=FakeMaster))
    return FakeMaster
