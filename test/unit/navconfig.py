"""The navigation's shipped configuration for the unit tests: config/navigation.yaml as a
``rospy.get_param`` stand-in (:func:`yaml_store`) and the mission it makes
(:func:`default_mission`)."""
import os

import numpy as np
import yaml

from apf_explorer.navigation import node as navnode
from apf_explorer.navigation.apf import ApfGains, ApfPlanner
from apf_explorer.navigation.controller import IoLinController
from apf_explorer.navigation.mission import Mission, MissionConfig, Room

ROOT = os.path.join(os.path.dirname(__file__), '..', '..')
CONFIG = os.path.join(ROOT, 'config', 'navigation.yaml')
WORLD = os.path.join(ROOT, 'worlds', 'rooms.world')
ROOMS = [Room('room1', (7.8, -2.5)), Room('room2', (-7.5, -1.5)), Room('room3', (7.5, 8.0))]


def yaml_store(profile='default', **overrides):
    raw = yaml.safe_load(open(CONFIG))
    store = {}

    def put(prefix, d):
        for k, v in d.items():
            store[prefix + k] = v
            if isinstance(v, dict):
                put(prefix + k + '/', v)
    put('~', raw)
    store['~profile'] = profile
    store['~world'] = WORLD       # navigation.launch's default: its rooms and base
    store.update({'~' + k: v for k, v in overrides.items()})
    return lambda name, default=None: store.get(name, default)


def default_mission(target, rooms=ROOMS, **overrides):
    cfg = navnode.read_params(yaml_store(**overrides))
    m = dict(cfg['mission'], rooms=rooms)
    return (Mission(MissionConfig(target_id=target, **m), ApfPlanner(ApfGains(**cfg['gains'])),
                    rng=np.random.default_rng(0)),
            IoLinController(**cfg['controller']))
