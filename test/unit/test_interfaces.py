"""Each node's ROS interface (apf_explorer.interfaces) against the code it declares and
the pages generated from it (issue 17, item 6): every rospy.Publisher, Subscriber,
Service, ServiceProxy and publisher or tf helper a node module calls is declared in its
INTERFACE with that name and type, every declaration is called; docs/topics.md and the
README's topic and service tables are what the declarations and the launch files give."""
import os
import textwrap

import pytest

from apf_explorer import docgen, interfaces, launchdoc
from apf_explorer.interfaces import (CALLS, PUBLISHES, SERVES, SUBSCRIBES, Interface,
                                     publishes, scan_source, subscribes)
from apf_explorer.paramschema import Param, Schema

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = interfaces.node_scripts(ROOT)
INFOS = interfaces.interfaces(ROOT)
#: the package's modules that make ROS calls for the nodes (not node modules themselves)
HELPERS = {'apf_explorer.simrate', 'apf_explorer.tfcache'}


def _scan(module):
    return scan_source(interfaces.module_source(module))


@pytest.mark.parametrize("executable", sorted(SCRIPTS))
def test_each_node_module_declares_exactly_the_calls_it_makes(executable):
    module = SCRIPTS[executable]
    sites, init = _scan(module)
    info = INFOS.get(executable)
    if not sites and not init:          # analyze_bag, check_config: no ROS I/O
        assert info is None, "%s declares an INTERFACE but makes no ROS call" % module
        return
    assert info is not None, "%s (nodes/%s) makes ROS calls but declares no INTERFACE" % (
        module, executable)
    assert interfaces.disagreements(info.interface, sites, init) == []


def test_the_interface_and_the_schema_name_the_same_node():
    for info in INFOS.values():
        if info.schema is not None:
            assert info.interface.node == info.schema.node


def test_every_module_with_ros_calls_is_a_node_or_a_known_helper():
    """A new helper that publishes or subscribes for a node must be known to the
    scanner (interfaces.CALLABLES) and listed here; bench/ and testing/ are harnesses."""
    nodes = set(SCRIPTS.values())
    src = os.path.join(ROOT, "src")
    found = set()
    for dirpath, _, files in os.walk(os.path.join(src, "apf_explorer")):
        rel = os.path.relpath(dirpath, src).replace(os.sep, ".")
        if rel.split(".")[1:2] in (["bench"], ["testing"]):
            continue
        for f in files:
            if f.endswith(".py"):
                module = rel + "." + f[:-3]
                with open(os.path.join(dirpath, f)) as fh:
                    if scan_source(fh.read())[0]:
                        found.add(module)
    assert found - nodes == HELPERS


def test_the_helpers_make_the_calls_the_scanner_assumes():
    tf_sites, _ = _scan('apf_explorer.tfcache')
    assert [(s.direction, s.names) for s in tf_sites] == [(SUBSCRIBES, ('/tf', '/tf_static'))]
    assert interfaces.CALLABLES['apf_explorer.tfcache.RawTfListener'][:2] == (
        SUBSCRIBES, ('/tf', '/tf_static'))
    sim_sites, _ = _scan('apf_explorer.simrate')
    # synchronous_publisher(name, data_class) is a rospy.Publisher of its arguments
    assert [(s.direction, s.names) for s in sim_sites] == [(PUBLISHES, ())]


def test_every_launch_file_starts_only_nodes_with_a_declared_interface():
    for path in launchdoc.launch_files(os.path.join(ROOT, "launch")):
        interfaces.graph(os.path.basename(path), ROOT, INFOS)      # raises if not


def test_docs_topics_md_and_the_readme_tables_are_up_to_date():
    assert interfaces.main(["--check"]) == 0


def test_the_readme_tables_hold_every_topic_and_service_of_the_mission():
    text = open(os.path.join(ROOT, "README.md")).read()
    g = interfaces.graph(interfaces.MISSION_LAUNCH, ROOT, INFOS)
    for kind, name in g:
        assert "| `%s` |" % name in text, (kind, name)
    # the names users type in the README's own examples are in the tables
    for name in ("/cmd_vel", "/odom", "/gazebo/set_model_state", "/odometry/reset_pose",
                 "/gazebo/reset_world", "/left_wheel_velocity_controller/command"):
        assert ("topic", name) in g or ("service", name) in g


def test_mission_launch_resolves_the_remaps_and_private_names():
    g = interfaces.graph(interfaces.MISSION_LAUNCH, ROOT, INFOS)

    def nodes(kind, name, direction):
        return sorted(ep.node for ep in g[(kind, name)][direction])
    # /clock remapped to the coarse and fine clocks (sim.launch, odometry.launch, ...)
    assert nodes("topic", "/sim/coarse_clock", SUBSCRIBES) == sorted([
        "robot_state_publisher", "aruco_marker_publisher", "slam_gmapping",
        "path_publisher", "mission_supervisor"])
    assert nodes("topic", "/sim/fine_clock", SUBSCRIBES) == ["odometry"]
    # aruco.launch remaps image and camera_info; private names under the node
    assert "aruco_marker_publisher" in nodes("topic", "/camera/rgb/image_raw", SUBSCRIBES)
    assert nodes("topic", "/aruco_marker_publisher/markers_list", PUBLISHES) == [
        "aruco_marker_publisher"]
    assert nodes("service", "/odometry/reset_pose", SERVES) == ["odometry"]
    assert nodes("service", "/gazebo/reset_simulation", CALLS) == ["fault_injector"]
    # the simulator's lockstep topic comes from the launch's lockstep_topics
    assert "sim" in nodes("topic", "/navigation/setpoint", SUBSCRIBES)
    # rviz's displays, from rviz/mission.rviz, under rviz:=true
    rviz = [ep for ep in g[("topic", "/navigation/markers")][SUBSCRIBES] if ep.node == "rviz"]
    assert rviz and rviz[0].label() == "rviz (`rviz:=true`)"


def test_resolve_follows_rospy_rules_and_remaps():
    assert interfaces.resolve("odom", "/odometry") == "/odom"
    assert interfaces.resolve("~reset_pose", "/odometry") == "/odometry/reset_pose"
    assert interfaces.resolve("/tf", "/ns/node") == "/tf"
    assert interfaces.resolve("scan", "/ns/node") == "/ns/scan"
    assert interfaces.resolve("/clock", "/a", {"/clock": "/sim/coarse_clock"}) == \
        "/sim/coarse_clock"
    assert interfaces.resolve("image", "/ns/a", {"image": "raw"}) == "/ns/raw"


SOURCE = textwrap.dedent('''
    import rospy
    from std_msgs.msg import String
    from std_srvs.srv import Empty
    from nav_msgs.msg import OccupancyGrid
    from rospy.numpy_msg import numpy_msg
    from other.names import TOPIC
    from apf_explorer.simrate import synchronous_publisher

    CLOCKS = {"fast": "clock", "slow": "sim/slow_clock"}
    NAME = "status"

    class Node:
        def __init__(self, names):
            pub = rospy.Publisher
            fast = synchronous_publisher if names else pub
            self.a = pub(NAME, String, queue_size=1)
            self.b = [fast(topic, String) for _, topic in CLOCKS.items()]
            service = rospy.resolve_name("gazebo/reset")
            rospy.ServiceProxy(service, Empty)
            rospy.Subscriber(TOPIC, numpy_msg(OccupancyGrid), None)
            rospy.Subscriber("raw", rospy.AnyMsg, None)
            for topic in names:
                rospy.Subscriber(topic, rospy.AnyMsg, None)
            rospy.Service("~" + "do", Empty, None)

    def main():
        rospy.init_node("thing", disable_rostime=True)
''')


def test_the_scanner_finds_names_through_constants_aliases_and_loops():
    sites, init = scan_source(SOURCE, lambda module: 'TOPIC = "map"'
                              if module == "other.names" else None)
    assert [(s.direction, s.names, s.type) for s in sites] == [
        (PUBLISHES, ("status",), "std_msgs/String"),
        (PUBLISHES, ("clock", "sim/slow_clock"), "std_msgs/String"),
        (CALLS, ("gazebo/reset",), "std_srvs/Empty"),
        (SUBSCRIBES, ("map",), "nav_msgs/OccupancyGrid"),
        (SUBSCRIBES, ("raw",), "any"),
        (SUBSCRIBES, (), "any"),                          # built at run time
        (SERVES, ("~do",), "std_srvs/Empty"),
    ]
    assert [(i.name, i.sim_time) for i in init] == [("thing", False)]


def test_a_function_argument_hides_the_module_constant_of_its_name():
    sites, _ = scan_source('import rospy\nNAME = "a"\n\ndef helper(NAME):\n'
                           '    return rospy.Publisher(NAME, None)\n')
    assert [(s.direction, s.names) for s in sites] == [(PUBLISHES, ())]


def _declared(*extra, drop=()):
    entries = [publishes("status", "std_msgs/String", "s"),
               publishes("clock", "std_msgs/String", "c"),
               publishes("sim/slow_clock", "std_msgs/String", "c"),
               interfaces.calls("gazebo/reset", "std_srvs/Empty", "r"),
               subscribes("map", "nav_msgs/OccupancyGrid", "m"),
               subscribes("raw", "sensor_msgs/LaserScan", "read raw"),
               subscribes(None, "any", "n", names_from="names"),
               interfaces.serves("~do", "std_srvs/Empty", "d")]
    return Interface("thing", [e for e in entries if e.name not in drop] + list(extra),
                     sim_time=False)


def test_a_declaration_that_matches_the_code_has_no_disagreement():
    sites, init = scan_source(SOURCE, lambda module: 'TOPIC = "map"')
    assert interfaces.disagreements(_declared(), sites, init) == []


def test_each_way_the_code_and_the_declaration_can_differ_is_named():
    sites, init = scan_source(SOURCE, lambda module: 'TOPIC = "map"')
    missing = interfaces.disagreements(_declared(drop=("status",)), sites, init)
    assert missing == ["thing: line 17 publishes 'status': not in INTERFACE"]
    unused = interfaces.disagreements(
        _declared(publishes("gone", "std_msgs/String", "g")), sites, init)
    assert unused == ["thing: INTERFACE declares publishes 'gone', which no call makes"]
    wrong_type = _declared(drop=("map",)).entries + [
        subscribes("map", "std_msgs/String", "m")]
    assert interfaces.disagreements(Interface("thing", wrong_type, sim_time=False),
                                    sites, init) == [
        "thing: line 21 subscribes 'map' as nav_msgs/OccupancyGrid, declared std_msgs/String"]
    no_runtime = Interface("thing", [e for e in _declared() if not e.names_from],
                           sim_time=False)
    assert interfaces.disagreements(no_runtime, sites, init) == [
        "thing: line 24 subscribes a name built at run time: declare it with built= or "
        "names_from="]
    other_node = Interface("other", _declared().entries, sim_time=True)
    assert interfaces.disagreements(other_node, sites, init)[:2] == [
        "other: rospy.init_node('thing') (line 28), declared node 'other'",
        "other: init_node follows /clock: False (line 28), declared sim_time=True"]


def test_rates_and_docs_take_the_parameters_defaults_and_units():
    schema = Schema("n", "config/n.yaml", [Param("rate", 40.0, float, "Hz sim", "r"),
                                          Param("frame", "odom", str, "", "f")])
    assert interfaces.expand("{rate}", schema, in_rate=True) == "40 Hz (`rate`)"
    assert interfaces.expand("every {rate:v}th, in `{frame:v}`", schema) == \
        "every 40th, in `odom`"
    with pytest.raises(ValueError, match="no parameter 'rat'"):
        interfaces.expand("{rat}", schema)
    for info in INFOS.values():              # every declaration's placeholders exist
        for entry in info.interface:
            interfaces.expand(entry.rate, info.schema, True)
            interfaces.expand(entry.doc, info.schema)


def test_an_entry_needs_a_name_or_a_parameter_and_a_type():
    with pytest.raises(ValueError):
        subscribes(None, "any", "neither")
    with pytest.raises(ValueError):
        subscribes("a", "Float64", "no package")
    with pytest.raises(ValueError, match="declared twice"):
        Interface("n", [subscribes("a", "std_msgs/String", ""),
                        subscribes("a", "std_msgs/String", "")])


def test_launch_nodes_pass_arguments_namespaces_remaps_and_conditions(tmp_path):
    (tmp_path / "inner.launch").write_text(textwrap.dedent('''
        <launch>
          <arg name="topic" default="/scan"/>
          <arg name="on" default="true"/>
          <group ns="robot">
            <remap from="/clock" to="/slow"/>
            <node pkg="p" type="t" name="a" if="$(arg on)">
              <remap from="scan" to="$(arg topic)"/>
              <rosparam param="names" subst_value="true">[$(arg topic)]</rosparam>
              <param name="k" value="$(arg topic)"/>
            </node>
          </group>
        </launch>'''))
    (tmp_path / "outer.launch").write_text(textwrap.dedent('''
        <launch>
          <arg name="extra" default=""/>
          <include file="%s/inner.launch">
            <arg name="topic" value="/front"/>
          </include>
          <node pkg="p" type="t" name="b" if="$(eval extra != '')"/>
        </launch>''' % tmp_path))
    a, b = launchdoc.launch_nodes(str(tmp_path / "outer.launch"), pkg_dir=str(tmp_path))
    assert (a.full_name, a.remaps, a.params, a.enabled, a.conditions) == (
        "/robot/a", {"/clock": "/slow", "scan": "/front"},
        {"names": "[/front]", "k": "/front"}, True, ())
    assert (b.full_name, b.enabled, b.conditions) == (
        "/b", False, ('if="$(eval extra != \'\')"',))
    assert interfaces.condition_label(b.conditions[0]) == "`extra:=...`"
    assert interfaces.condition_label('if="$(arg rviz)"') == "`rviz:=true`"


def test_a_generated_region_of_a_hand_written_file(tmp_path):
    text = "intro\n%s\nold\n%s\nafter\n" % (docgen.BEGIN % ("gen", "t"), docgen.END % "t")
    out = docgen.splice(text, "gen", "t", "| a |\n| b |\n")
    assert out == "intro\n%s\n\n| a |\n| b |\n\n%s\nafter\n" % (
        docgen.BEGIN % ("gen", "t"), docgen.END % "t")
    with pytest.raises(ValueError, match="no region 'u'"):
        docgen.splice(text, "gen", "u", "x")
    page, readme = tmp_path / "page.md", tmp_path / "README.md"
    readme.write_text(text)
    regions = [(str(readme), "t", "new")]
    assert docgen.write_or_check("gen", str(page), "p", ["--check"], regions=regions) == 1
    assert docgen.write_or_check("gen", str(page), "p", ["--markdown"], regions=regions) == 0
    assert docgen.write_or_check("gen", str(page), "p", ["--check"], regions=regions) == 0
    assert "\nnew\n" in readme.read_text() and page.read_text() == "p"
