"""The ``fault_injector`` node: runs a fault schedule (apf_explorer.faults.schedule)
against a running mission, in simulated time. Off by default: mission.launch starts it
only when its ``faults`` argument names a schedule file.

What it does:

- at start, loads and checks ``~schedule`` (a bad file or entry: one line naming it,
  exit status 2, nothing injected) and publishes it, latched, as JSON on
  ``faults/schedule`` (std_msgs/String). The producers apply their windows themselves,
  on the exact step of their own clock: the simulator (scan_loss, lidar_noise,
  imu_drift, wheel_slip; sim/faults.py) and the odometry node (odom_loss). Nodes that
  never receive the topic behave as without faults;
- fires the one-shot events at their simulated time: ``kill_node`` sends the node's
  process (its pid from the node's own XML-RPC getPid, local processes only) SIGKILL,
  SIGTERM or SIGINT; ``reset_simulation`` calls ``gazebo/reset_simulation``. Each fires
  once per run, also if simulated time jumps back and passes its time again;
- publishes ``faults/active`` (std_msgs/String, latched): the labels of the windows that
  hold now, e.g. "scan_loss#1", or "none", on every change, and ``faults/events``
  (std_msgs/String, latched, the last one) "<t> <label> <what was done>" for each event.

Windows are functions of simulated time: after a reset they hold again on the new time
line. The node keeps running after the last entry (it is required in mission.launch).

Private parameters (config/faults.yaml): ``~schedule`` (path, required), ``~rate`` [Hz,
simulated] 100 (how often events and the active set are checked), ``~service_timeout``
[s, wall] 10 (waiting for gazebo/reset_simulation), ``~xmlrpc_timeout`` [s, wall] 2
(asking a node for its pid).
"""
import os
import signal

import rospy
from std_msgs.msg import String
from std_srvs.srv import Empty

from apf_explorer import params
from apf_explorer.errors import run_main
from apf_explorer.faults.graph import node_pid
from apf_explorer.faults.schedule import load
from apf_explorer.interfaces import Interface, calls, publishes
from apf_explorer.paramschema import Param, Schema
from apf_explorer.simrate import SimTicker, TimeJumpedBack

PROG = 'fault_injector'
SIGNALS = {'KILL': signal.SIGKILL, 'TERM': signal.SIGTERM, 'INT': signal.SIGINT}


SCHEMA = Schema('fault_injector', 'config/faults.yaml', [
    Param('schedule', '', str, '', "path of the schedule YAML (the launch arg sets it; "
          "required)"),
    Param('rate', 100.0, float, 'Hz, simulated', "events and faults/active are checked this "
          "often", above=0),
    Param('service_timeout', 10.0, float, 's, wall', "wait for gazebo/reset_simulation "
          "before giving up", above=0),
    Param('xmlrpc_timeout', 2.0, float, 's, wall', "wait for a node's getPid answer "
          "(kill_node)", above=0),
], doc="The fault injector (`apf_explorer.faults.node`), only with `faults:=`.")


INTERFACE = Interface('fault_injector', [
    publishes('faults/schedule', 'std_msgs/String', "latched, the schedule as JSON: the "
              "simulator and the odometry apply their windows themselves", rate='once'),
    publishes('faults/active', 'std_msgs/String', "latched, the labels of the windows that "
              "hold now (e.g. `scan_loss#1`), or `none`", rate='on change'),
    publishes('faults/events', 'std_msgs/String', "latched, the last event: \"<t> <label> "
              "<what was done>\"", rate='each event'),
    calls('gazebo/reset_simulation', 'std_srvs/Empty', "a `reset_simulation` event",
          when='a reset_simulation entry'),
])


@SCHEMA.document
class FaultInjector(object):
    """See the module docstring."""

    def __init__(self, get_param=None):
        cfg = SCHEMA.read(get_param or rospy.get_param)
        path = cfg.schedule.strip()
        if not path:
            raise params.ParamError("parameter ~schedule is empty: expected the path of a "
                                    "fault schedule YAML (see apf_explorer.faults.schedule)")
        self.path = os.path.abspath(os.path.expanduser(path))
        self.rate = cfg.rate
        self.service_timeout = cfg.service_timeout
        self.xmlrpc_timeout = cfg.xmlrpc_timeout
        self.schedule = load(self.path)
        self.fired = set()           # indices of the events already fired
        self._active = None
        self.p_schedule = rospy.Publisher('faults/schedule', String, queue_size=1, latch=True)
        self.p_active = rospy.Publisher('faults/active', String, queue_size=10, latch=True)
        self.p_events = rospy.Publisher('faults/events', String, queue_size=10, latch=True)
        self.p_schedule.publish(String(self.schedule.to_json()))
        rospy.loginfo("%s: %s: %d entries: %s", PROG, self.path, len(self.schedule),
                      "; ".join(f.describe() for f in self.schedule.faults) or "none")

    # -- events ------------------------------------------------------------------------
    def fire(self, fault, t):
        """Run one event; returns the line published on faults/events."""
        if fault.kind == 'kill_node':
            name, sig = fault.options['node'], fault.options['signal']
            try:
                pid = node_pid(name, rospy.get_name(), self.xmlrpc_timeout)
                os.kill(pid, SIGNALS[sig])
                what = "%s: SIG%s sent to pid %d" % (name, sig, pid)
            except (LookupError, OSError) as err:
                what = "%s: not killed: %s" % (name, err)
                rospy.logerr("%s: %s %s", PROG, fault.label(), what)
        elif fault.kind == 'reset_simulation':
            service = rospy.resolve_name('gazebo/reset_simulation')
            try:
                rospy.wait_for_service(service, timeout=self.service_timeout)
                rospy.ServiceProxy(service, Empty)()
                what = "%s called" % service
            except (rospy.ROSException, rospy.ServiceException) as err:
                what = "%s failed: %s" % (service, err)
                rospy.logerr("%s: %s %s", PROG, fault.label(), what)
        else:
            raise ValueError("not an event: %s" % fault.kind)
        line = "%.3f %s %s" % (t, fault.label(), what)
        self.p_events.publish(String(line))
        rospy.logwarn("%s: t=%.3f s: %s %s", PROG, t, fault.label(), what)
        return line

    def step(self, t):
        """Everything due at simulated time ``t`` [s]: events, then the active set."""
        for fault in self.schedule.events():
            if fault.index not in self.fired and t >= fault.start:
                self.fired.add(fault.index)
                self.fire(fault, t)
        labels = " ".join(f.label() for f in self.schedule.active(t)) or "none"
        if labels != self._active:
            self._active = labels
            self.p_active.publish(String(labels))
            rospy.loginfo("%s: t=%.3f s: active faults: %s", PROG, t, labels)

    def spin(self):
        ticker = SimTicker(self.rate)
        while not rospy.is_shutdown():
            try:
                stamps = ticker.wait()
            except TimeJumpedBack as jump:
                rospy.loginfo("%s: %s: windows hold again on the new time line, events "
                              "already fired do not fire again", PROG, jump)
                continue
            except rospy.ROSInterruptException:
                break
            if stamps:
                self.step(rospy.get_time())


def _main():
    from apf_explorer import rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    rospy.init_node(PROG)
    FaultInjector().spin()
    return 0


def main():
    """Entry point of nodes/fault_injector: a bad schedule -> one line on stderr, exit 2."""
    run_main(_main, PROG)
