"""One declaration per node of its ROS interface: the topics it publishes and subscribes
to, the services it serves and calls.

A node module declares it once, beside its parameter ``SCHEMA``
(:mod:`apf_explorer.paramschema`), with the names as the code writes them::

    INTERFACE = Interface('odometry', [
        subscribes('diff_wheels/vel', 'std_msgs/Float32MultiArray', "[left, right] [rad/s]"),
        publishes('odom', 'nav_msgs/Odometry', "the pose estimate", rate='{rate}'),
        serves('~reset_pose', 'apf_explorer/ResetPose', "put the estimate at a pose"),
    ])

A rate or doc may name a parameter of the node's SCHEMA in braces: ``{rate}`` is written
as its default with its unit ("200 Hz"; in a rate also the parameter's name),
``{rate:v}`` as the value alone, so the docs say what config/*.yaml says (a test holds
those to the schemas). A name the code builds at run time is declared with ``built=``
(how it is built), a list of names read from a parameter with ``names_from=``.

The same declarations are what the rest is generated from or checked against:

- ``docs/topics.md`` and the README's topic and service tables, written by
  ``python -m apf_explorer.interfaces --markdown`` (``--check`` says whether they are up
  to date): every topic and service of mission.launch with its publishers and
  subscribers, the names resolved through the launch files' namespaces and remaps
  (:func:`apf_explorer.launchdoc.launch_nodes`), then each node's interface;
- the code: :func:`scan_source` finds, with :mod:`ast`, every rospy.Publisher,
  Subscriber, Service, ServiceProxy, wait_for_service, wait_for_message,
  simrate.synchronous_publisher, tfcache.RawTfListener and tf2_ros listener or
  broadcaster of a module and the names it can take; a unit test holds each node
  module's calls and its INTERFACE to each other, both ways.

rospy-free: the node modules import rospy, this module does not (:func:`interfaces`
imports them).
"""
import ast
import dataclasses
import importlib
import importlib.util
import os
import re
import sys

PUBLISHES, SUBSCRIBES, SERVES, CALLS = 'publishes', 'subscribes', 'serves', 'calls'
DIRECTIONS = (PUBLISHES, SUBSCRIBES, SERVES, CALLS)
TOPIC_DIRECTIONS = (PUBLISHES, SUBSCRIBES)
#: the launch file whose nodes the topic tables show
MISSION_LAUNCH = 'mission.launch'
CLOCK_TYPE = 'rosgraph_msgs/Clock'
TF_TYPE = 'tf2_msgs/TFMessage'


@dataclasses.dataclass(frozen=True)
class Entry:
    """One topic or service of a node.

    direction: publishes, subscribes, serves or calls; name: as the code gives it
    ('odom' relative, '~entropy' private, '/tf' global; None with ``names_from``); type:
    'pkg/Type' (what the bytes are when the code reads them raw), or 'any'; doc: one
    line; rate: nominal, in simulated time ('' = none to speak of); when: the condition
    under which the node has it ('' = always); built: how the code builds the name at
    run time ('' = written in the call, or in a constant the call reads); names_from: a
    list parameter whose entries are the names."""
    direction: str
    name: object
    type: str
    doc: str
    rate: str = ''
    when: str = ''
    built: str = ''
    names_from: str = ''

    def __post_init__(self):
        if self.direction not in DIRECTIONS:
            raise ValueError("%s: unknown direction %r" % (self.name, self.direction))
        if (self.name is None) == (not self.names_from):
            raise ValueError("give a name or names_from, not both: %r" % (self,))
        if not re.fullmatch(r"\w+/\w+|any", self.type or ''):
            raise ValueError("%s: type %r: expected 'pkg/Type' or 'any'" % (self.name,
                                                                            self.type))

    @property
    def is_topic(self):
        return self.direction in TOPIC_DIRECTIONS


def publishes(name, type, doc, **kw):
    return Entry(PUBLISHES, name, type, doc, **kw)


def subscribes(name, type, doc, **kw):
    return Entry(SUBSCRIBES, name, type, doc, **kw)


def serves(name, type, doc, **kw):
    return Entry(SERVES, name, type, doc, **kw)


def calls(name, type, doc, **kw):
    return Entry(CALLS, name, type, doc, **kw)


class Interface:
    """The ROS interface of one node. node: the name the node gives rospy.init_node (and
    the launch files); entries: :class:`Entry` s; sim_time: whether rospy follows
    /clock in the node (False: init_node(..., disable_rostime=True)); doc: one line for
    the docs."""

    def __init__(self, node, entries, sim_time=True, doc=''):
        self.node = node
        self.entries = list(entries)
        self.sim_time = sim_time
        self.doc = doc
        seen = set()
        for e in self.entries:
            key = (e.direction, e.name or e.names_from)
            if key in seen:
                raise ValueError("%s: %s %s declared twice" % (node, e.direction, key[1]))
            seen.add(key)

    def __iter__(self):
        return iter(self.entries)

    def with_clock(self):
        """The entries, after the /clock subscription rospy (or roscpp) makes itself
        (unless the node declares its own: a callback on the same subscription)."""
        own = any(e.direction == SUBSCRIBES and e.name == '/clock' for e in self.entries)
        extra = [subscribes('/clock', CLOCK_TYPE, "simulated time (/use_sim_time)")] \
            if self.sim_time and not own else []
        return extra + self.entries


# -- names -------------------------------------------------------------------------------
def resolve(name, node, remaps=None):
    """The global name of ``name`` in node ``node`` (its full name, e.g. '/odometry'),
    as rospy resolves it ('/abs' as is, '~private' under the node, 'relative' in its
    namespace), then mapped by ``remaps`` ({from: to}, both resolved the same way)."""
    def plain(n):
        if n.startswith('/'):
            out = n
        elif n.startswith('~'):
            out = node.rstrip('/') + '/' + n[1:]
        else:
            out = node.rsplit('/', 1)[0] + '/' + n
        return re.sub('/+', '/', out).rstrip('/') or '/'
    resolved = plain(name)
    for src, dst in (remaps or {}).items():
        if src and dst and not src.startswith('__') and plain(src) == resolved:
            return plain(dst)
    return resolved


# -- {param} in rates and docs -----------------------------------------------------------
_PLACEHOLDER = re.compile(r"\{([A-Za-z_][\w/]*)(:v)?\}")


def _number(value):
    return '%g' % value if isinstance(value, float) else str(value)


def expand(text, schema, in_rate=False):
    """``text`` with each ``{param}`` as the parameter's default and unit (in a rate
    with the parameter's name after it), ``{param:v}`` as the value alone. Raises
    ValueError naming a parameter the schema does not have."""
    def sub(match):
        name, bare = match.group(1), match.group(2)
        if schema is None or name not in schema.names:
            raise ValueError("%r names no parameter %r of %s" % (
                text, name, schema.node if schema is not None else 'a node without SCHEMA'))
        p = schema[name]
        value = _number(p.default)
        unit = re.split(r"[ ,]", p.unit)[0] if p.unit and p.unit != '-' else ''
        if bare:
            return value
        out = value + (' ' + unit if unit else '')
        return out + (' (`%s`)' % name if in_rate else '')
    return _PLACEHOLDER.sub(sub, text or '')


# -- the code's calls (ast) --------------------------------------------------------------
#: callables (module.name as imported) -> (direction, the names when fixed, else None =
#: the call's first argument; the type when fixed, else None = its second argument)
CALLABLES = {
    'rospy.Publisher': (PUBLISHES, None, None),
    'apf_explorer.simrate.synchronous_publisher': (PUBLISHES, None, None),
    'rospy.Subscriber': (SUBSCRIBES, None, None),
    'rospy.wait_for_message': (SUBSCRIBES, None, None),
    'rospy.Service': (SERVES, None, None),
    'rospy.ServiceProxy': (CALLS, None, None),
    'rospy.wait_for_service': (CALLS, None, ''),
    'apf_explorer.tfcache.RawTfListener': (SUBSCRIBES, ('/tf', '/tf_static'), TF_TYPE),
    'tf2_ros.TransformListener': (SUBSCRIBES, ('/tf', '/tf_static'), TF_TYPE),
    'tf2_ros.TransformBroadcaster': (PUBLISHES, ('/tf',), TF_TYPE),
    'tf2_ros.StaticTransformBroadcaster': (PUBLISHES, ('/tf_static',), TF_TYPE),
}


@dataclasses.dataclass(frozen=True)
class Site:
    """A call of one of :data:`CALLABLES` in a module: direction; names: the names it
    can take, found statically (() when the code builds it at run time); type:
    'pkg/Type', 'any' (rospy.AnyMsg) or '' (not found); line."""
    direction: str
    names: tuple
    type: str
    line: int


@dataclasses.dataclass(frozen=True)
class InitNode:
    """A module's rospy.init_node call: the name (None if not found statically) and
    whether rospy follows /clock."""
    name: object
    sim_time: bool
    line: int


@dataclasses.dataclass(frozen=True)
class _Callable:
    """A local alias of one of :data:`CALLABLES` (``pub = rospy.Publisher``)."""
    dotted: str


def _literal(node):
    try:
        return ast.literal_eval(node)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return None


def module_source(module):
    """The source of an importable module (found, not imported), or None."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith('.py'):
        return None
    with open(spec.origin) as fh:
        return fh.read()


class _Scanner(ast.NodeVisitor):
    """One module's :class:`Site` s and :class:`InitNode` s (see :func:`scan_source`)."""

    def __init__(self, tree, find_source):
        self.sites, self.init = [], []
        self.imports = {}               # local name -> dotted origin
        self.constants = {}             # module-level NAME -> literal value
        self.scopes = []                # [{name: [possible values] or None}], innermost last
        self._find_source = find_source
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                for a in node.names:
                    self.imports[a.asname or a.name] = node.module + '.' + a.name
            elif isinstance(node, ast.Import):
                for a in node.names:
                    local = a.asname or a.name.split('.')[0]
                    self.imports[local] = a.name if a.asname else local
        for stmt in tree.body:
            if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1 \
                    and isinstance(stmt.targets[0], ast.Name):
                value = _literal(stmt.value)
                if value is not None:
                    self.constants[stmt.targets[0].id] = value
        self.visit(tree)

    # -- values of expressions
    def _imported_constant(self, dotted):
        module, _, name = dotted.rpartition('.')
        source = self._find_source(module) if module else None
        if source is None:
            return None
        for stmt in ast.parse(source).body:
            if isinstance(stmt, ast.Assign) and any(
                    isinstance(t, ast.Name) and t.id == name for t in stmt.targets):
                return _literal(stmt.value)
        return None

    def _lookup(self, name):
        """[possible values] of a name, or None (not known statically)."""
        for scope in reversed(self.scopes):
            if name in scope:
                return scope[name]
        if name in self.constants:
            return [self.constants[name]]
        if name in self.imports:
            value = self._imported_constant(self.imports[name])
            return None if value is None else [value]
        return None

    def values(self, node):
        """[possible values] of an expression, or None."""
        literal = _literal(node)
        if literal is not None:
            return [literal]
        if isinstance(node, ast.Name):
            return self._lookup(node.id)
        if isinstance(node, ast.IfExp):
            a, b = self.values(node.body), self.values(node.orelse)
            return None if a is None or b is None else a + b
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
            a, b = self.values(node.left), self.values(node.right)
            if a is None or b is None or not all(isinstance(v, str) for v in a + b):
                return None
            return [x + y for x in a for y in b]
        if isinstance(node, ast.Subscript):
            bases, keys = self.values(node.value), self.values(node.slice)
            if bases is None or keys is None:
                return None
            try:
                return [base[key] for base in bases for key in keys]
            except (KeyError, IndexError, TypeError):
                return None
        if isinstance(node, ast.Call):
            if self.dotted(node.func) == 'rospy.resolve_name' and node.args:
                return self.values(node.args[0])
            if isinstance(node.func, ast.Attribute) and node.func.attr in (
                    'items', 'keys', 'values') and not node.args:
                bases = self.values(node.func.value)
                if bases is None or not all(isinstance(b, dict) for b in bases):
                    return None
                return [list(getattr(b, node.func.attr)()) for b in bases]
        return None

    def dotted(self, node):
        """The dotted origin of a callable expression ('rospy.Publisher'), through the
        module's imports and the function's aliases (pub = rospy.Publisher)."""
        if isinstance(node, ast.Name):
            local = next((s[node.id] for s in reversed(self.scopes) if node.id in s), None)
            if local and all(isinstance(a, _Callable) for a in local) and \
                    len({CALLABLES[a.dotted][0] for a in local}) == 1:
                return local[0].dotted
            return self.imports.get(node.id, node.id)
        if isinstance(node, ast.Attribute):
            base = self.dotted(node.value)
            return base + '.' + node.attr if base else None
        return None

    def type_of(self, node):
        """'pkg/Type' of a message or service class expression, 'any', or ''."""
        if node is None:
            return ''
        if isinstance(node, ast.Call) and node.args and \
                (self.dotted(node.func) or '').endswith('numpy_msg'):
            return self.type_of(node.args[0])
        dotted = self.dotted(node) or ''
        if dotted == 'rospy.AnyMsg':
            return 'any'
        parts = dotted.split('.')
        if len(parts) >= 3 and parts[-2] in ('msg', 'srv'):
            return '%s/%s' % (parts[0], parts[-1])
        return ''

    # -- scopes
    def _bind(self, scope, target, values):
        if isinstance(target, ast.Name):
            if values is None:
                scope[target.id] = None
            elif scope.get(target.id, []) is not None:
                scope[target.id] = scope.get(target.id, []) + list(values)
        elif isinstance(target, (ast.Tuple, ast.List)):
            for i, elt in enumerate(target.elts):
                parts = None
                if values is not None:
                    try:
                        parts = [v[i] for v in values if len(v) == len(target.elts)]
                    except TypeError:
                        parts = None
                self._bind(scope, elt, parts)

    def _iter_values(self, node):
        """[possible elements] of an iterable expression, or None."""
        iterables = self.values(node)
        if iterables is None:
            return None
        out = []
        for it in iterables:
            if isinstance(it, dict):
                it = list(it)
            if not isinstance(it, (list, tuple)):
                return None
            out.extend(it)
        return out

    def _as_callable(self, node):
        """A :class:`_Callable` when ``node`` is one of :data:`CALLABLES` (or a choice of
        two of the same direction, ``a if x else b``), else None."""
        if isinstance(node, ast.IfExp):
            a, b = self._as_callable(node.body), self._as_callable(node.orelse)
            if a and b and CALLABLES[a.dotted][0] == CALLABLES[b.dotted][0]:
                return a
            return None
        if isinstance(node, (ast.Name, ast.Attribute)):
            dotted = self.dotted(node)
            return _Callable(dotted) if dotted in CALLABLES else None
        return None

    def visit_FunctionDef(self, node):
        """A function's simple assignments and for loops bound in its scope, in source
        order (a name assigned anything not known statically, or an argument: None)."""
        args = node.args
        scope = {a.arg: None for a in args.posonlyargs + args.args + args.kwonlyargs +
                 [a for a in (args.vararg, args.kwarg) if a is not None]}
        self.scopes.append(scope)
        bindings = [n for n in ast.walk(node) if isinstance(n, (ast.Assign, ast.For))]
        for n in sorted(bindings, key=lambda n: (n.lineno, n.col_offset)):
            if isinstance(n, ast.Assign):
                for target in n.targets:
                    alias = self._as_callable(n.value)
                    self._bind(scope, target, [alias] if alias else self.values(n.value))
            else:
                self._bind(scope, n.target, self._iter_values(n.iter))
        self.generic_visit(node)
        self.scopes.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def _visit_comprehension(self, node):
        scope = {}
        self.scopes.append(scope)
        for gen in node.generators:
            self._bind(scope, gen.target, self._iter_values(gen.iter))
        self.generic_visit(node)
        self.scopes.pop()

    visit_ListComp = visit_SetComp = visit_GeneratorExp = visit_DictComp = \
        _visit_comprehension

    def _argument(self, node, index, keywords):
        if len(node.args) > index:
            return node.args[index]
        return next((k.value for k in node.keywords if k.arg in keywords), None)

    def visit_Call(self, node):
        dotted = self.dotted(node.func)
        if dotted == 'rospy.init_node':
            names = self.values(node.args[0]) if node.args else None
            no_time = any(k.arg == 'disable_rostime' and _literal(k.value) is True
                          for k in node.keywords)
            self.init.append(InitNode(names[0] if names and len(names) == 1 else None,
                                      not no_time, node.lineno))
        elif dotted in CALLABLES:
            direction, fixed, fixed_type = CALLABLES[dotted]
            names = fixed
            if names is None:
                arg = self._argument(node, 0, ('name', 'topic', 'service'))
                found = self.values(arg) if arg is not None else None
                names = tuple(found) if found and all(isinstance(v, str) for v in found) \
                    else ()
            type_ = fixed_type
            if type_ is None:
                type_ = self.type_of(self._argument(
                    node, 1, ('data_class', 'service_class', 'topic_type')))
            self.sites.append(Site(direction, tuple(names), type_, node.lineno))
        self.generic_visit(node)


def scan_source(source, find_source=module_source):
    """([:class:`Site`], [:class:`InitNode`]) of a module's source.

    A name is found when the call's argument is a string, a constant of the module (or
    one it imports from another module, read from that module's source by
    ``find_source``), a local variable assigned such a value or ``rospy.resolve_name``
    of one, a concatenation of those, or the variable of a loop or comprehension over a
    literal or constant collection (``for n, topic in CLOCKS.items()``); a local alias of
    a callable (``pub = rospy.Publisher``, ``fast = synchronous_publisher if x else
    pub``) is followed. Anything else leaves the site's names empty: built at run time."""
    scanner = _Scanner(ast.parse(source), find_source)
    return scanner.sites, scanner.init


def disagreements(interface, sites, init):
    """Where a module's calls (:func:`scan_source`) and its INTERFACE differ, one line
    each ([] when they agree): a call with a name not declared (or declared with another
    type), a declared name no call has, a call whose name is built at run time without
    a declaration saying so (``built``/``names_from``) or such a declaration without
    such a call, an init_node with another name or time source."""
    out = []
    where = interface.node
    for call in init:
        if call.name != interface.node:
            out.append("%s: rospy.init_node(%r) (line %d), declared node %r"
                       % (where, call.name, call.line, interface.node))
        if call.sim_time != interface.sim_time:
            out.append("%s: init_node follows /clock: %s (line %d), declared sim_time=%s"
                       % (where, call.sim_time, call.line, interface.sim_time))
    literal = {(e.direction, e.name): e for e in interface
               if not (e.built or e.names_from)}
    runtime = [e for e in interface if e.built or e.names_from]
    found = set()
    for site in sites:
        if not site.names:
            if not any(e.direction == site.direction for e in runtime):
                out.append("%s: line %d %s a name built at run time: declare it with "
                           "built= or names_from=" % (where, site.line, site.direction))
            continue
        for name in site.names:
            entry = literal.get((site.direction, name))
            if entry is None:
                out.append("%s: line %d %s %r: not in INTERFACE" % (
                    where, site.line, site.direction, name))
                continue
            found.add((site.direction, name))
            if site.type not in ('', 'any') and site.type != entry.type:
                out.append("%s: line %d %s %r as %s, declared %s" % (
                    where, site.line, site.direction, name, site.type, entry.type))
    for key in sorted(set(literal) - found):
        out.append("%s: INTERFACE declares %s %r, which no call makes" % ((where,) + key))
    for entry in runtime:
        if not any(s.direction == entry.direction and not s.names for s in sites):
            out.append("%s: INTERFACE declares %s %r built at run time, but every %s call "
                       "has a fixed name" % (where, entry.direction,
                                             entry.name or entry.names_from,
                                             entry.direction))
    return out


# -- the package's nodes -----------------------------------------------------------------
def node_scripts(pkg_dir=None):
    """{executable: module} of nodes/*: each script's ``from apf_explorer.X import main``."""
    from apf_explorer.package import package_path
    nodes_dir = os.path.join(pkg_dir or package_path(), 'nodes')
    found = {}
    for name in sorted(os.listdir(nodes_dir)):
        with open(os.path.join(nodes_dir, name)) as fh:
            tree = ast.parse(fh.read())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and any(a.name == 'main' for a in node.names):
                found[name] = node.module
    return found


@dataclasses.dataclass
class NodeInfo:
    """A node of the package: executable (nodes/NAME), module, interface, schema."""
    executable: str
    module: str
    interface: Interface
    schema: object


def interfaces(pkg_dir=None):
    """{executable: :class:`NodeInfo`} of every node script whose module declares an
    INTERFACE (importing the modules: needs rospy)."""
    out = {}
    for executable, module in node_scripts(pkg_dir).items():
        mod = importlib.import_module(module)
        interface = getattr(mod, 'INTERFACE', None)
        if interface is not None:
            out[executable] = NodeInfo(executable, module, interface,
                                       getattr(mod, 'SCHEMA', None))
    return out


#: nodes of other packages the launch files start: (pkg, type) -> Interface
EXTERNAL = {
    ('robot_state_publisher', 'robot_state_publisher'): Interface('robot_state_publisher', [
        subscribes('joint_states', 'sensor_msgs/JointState',
                   "the wheel joints (sim.launch asks the simulator for 10 Hz: "
                   "`subscribe_rates`)"),
        publishes('/tf', TF_TYPE, "the wheels' frames, with each /joint_states"),
        publishes('/tf_static', TF_TYPE, "the URDF's fixed frames (chassis, hokuyo, imu, "
                  "camera)", rate='latched, once'),
    ], doc="ROS's robot_state_publisher on `robot_description` (launch/sim.launch)."),
}

#: rviz display class -> the type of its topic
RVIZ_TYPES = {
    'rviz/Map': 'nav_msgs/OccupancyGrid', 'rviz/MarkerArray': 'visualization_msgs/MarkerArray',
    'rviz/LaserScan': 'sensor_msgs/LaserScan', 'rviz/Path': 'nav_msgs/Path',
    'rviz/Image': 'sensor_msgs/Image', 'rviz/Marker': 'visualization_msgs/Marker',
    'rviz/Odometry': 'nav_msgs/Odometry',
}


def rviz_interface(config_path):
    """rviz's subscriptions, from its config file: tf and each enabled display's topic."""
    import yaml
    with open(config_path) as fh:
        config = yaml.safe_load(fh)
    entries = [subscribes('/tf', TF_TYPE, "the frames of every display"),
               subscribes('/tf_static', TF_TYPE, "the frames of every display")]
    for display in config['Visualization Manager']['Displays']:
        topic = next((display[k] for k in ('Topic', 'Marker Topic', 'Image Topic')
                      if display.get(k)), None)
        if topic and display.get('Enabled', True):
            entries.append(subscribes(topic, RVIZ_TYPES.get(display['Class'], 'any'),
                                      "display '%s'" % display['Name']))
    return Interface('rviz', entries, doc="rviz with `rviz/%s`" % os.path.basename(
        config_path))


def recorder_interface(record_config):
    """The mission's ``rosbag record`` (started by the supervisor with ``record``): the
    topics of config/record.yaml."""
    import yaml
    with open(record_config) as fh:
        config = yaml.safe_load(fh) or {}
    entries = []
    for key, when in (('topics', ''), ('tf', '`record_tf:=true`'),
                      ('images', '`record_images:=true`')):
        for topic in config.get(key) or ():
            entries.append(subscribes(topic, 'any', "recorded into the run folder's bag",
                                      when=when))
    return Interface('mission_recorder', entries, doc="`rosbag record`, started by the "
                     "mission supervisor with `record:=true` (config/record.yaml)")


# -- mission.launch as a graph -----------------------------------------------------------
def condition_label(text):
    """A launch condition in a user's words: 'if="$(arg rviz)"' -> '`rviz:=true`',
    'if="$(eval faults != \'\')"' -> '`faults:=...`'; others as written."""
    match = re.fullmatch(r'(if|unless)="\$\(arg (\w+)\)"', text)
    if match:
        return '`%s:=%s`' % (match.group(2), 'true' if match.group(1) == 'if' else 'false')
    match = re.fullmatch(r'if="\$\(eval (\w+) != \'\'\)"', text)
    if match:
        return '`%s:=...`' % match.group(1)
    return text


@dataclasses.dataclass
class Endpoint:
    """One node's side of a topic or service: the node (its launch name), the entry,
    the schema (for the rate), the conditions the node stands under, and its rank (the
    node's place in the launch, the entry's in the declaration: the tables' order)."""
    node: str
    entry: Entry
    schema: object
    conditions: tuple
    rank: tuple

    def label(self):
        when = [condition_label(c) for c in self.conditions] + \
            ([self.entry.when] if self.entry.when else [])
        return '%s%s' % (self.node, ' (%s)' % '; '.join(when) if when else '')


def _launch_interface(node, infos):
    """(Interface, schema) of a launch node; ValueError if none is declared."""
    if node.pkg == 'apf_explorer':
        info = infos.get(node.type)
        if info is None:
            raise ValueError("%s: node %s (%s) declares no INTERFACE" % (
                node.launch, node.name, node.type))
        return info.interface, info.schema
    if node.pkg == 'rviz':
        match = re.search(r"-d\s+(\S+)", node.args or '')
        if not match:
            raise ValueError("%s: rviz without -d CONFIG" % node.launch)
        return rviz_interface(match.group(1)), None
    if (node.pkg, node.type) in EXTERNAL:
        return EXTERNAL[(node.pkg, node.type)], None
    raise ValueError("%s: node %s of package %s: no interface declared in "
                     "apf_explorer.interfaces.EXTERNAL" % (node.launch, node.name, node.pkg))


def _names_from(entry, node, schema):
    """The names of a ``names_from`` entry: the node's parameter in the launch, else the
    schema's default."""
    import yaml
    value = node.params.get(entry.names_from) if node is not None else None
    if value is None:
        return list(schema[entry.names_from].default) if schema is not None else []
    try:
        names = yaml.safe_load(value)
    except yaml.YAMLError:
        return []
    return [str(n) for n in names] if isinstance(names, list) else []


@dataclasses.dataclass
class _Started:
    """A node in the graph: its name, interface, schema, conditions, full name, remaps,
    the LaunchNode (None for what the supervisor starts) and whether it is this
    package's (its topics come first in the tables)."""
    name: str
    interface: Interface
    schema: object
    conditions: tuple
    full_name: str
    remaps: dict
    launched: object
    own: bool


def _supervised(pkg_dir, infos, supervisor):
    """What the mission supervisor (LaunchNode ``supervisor``) starts: its recorder
    (on the clock of its ``record_clock_topic``) and, at the end, map_saver."""
    from apf_explorer.supervisor import RECORDER
    schema = infos[supervisor.type].schema
    clock = supervisor.params.get('record_clock_topic') or \
        schema['record_clock_topic'].default
    saver = infos['map_saver']
    return [_Started(RECORDER, recorder_interface(os.path.join(pkg_dir, 'config',
                                                               'record.yaml')),
                     None, supervisor.conditions + ('`record:=true`',), '/' + RECORDER,
                     {'/clock': clock} if clock.strip() else {}, None, True),
            _Started(saver.interface.node, saver.interface, saver.schema,
                     supervisor.conditions + ('at the end, with `mapping`',),
                     '/' + saver.interface.node, {}, None, True)]


def graph(launch=MISSION_LAUNCH, pkg_dir=None, infos=None):
    """{(kind, global name): {direction: [Endpoint]}} of every node ``launch`` starts
    (kind 'topic' or 'service'), and of what the mission supervisor starts."""
    from apf_explorer import launchdoc
    from apf_explorer.package import package_path
    pkg_dir = pkg_dir or package_path()
    infos = interfaces(pkg_dir) if infos is None else infos
    started, supervised = [], []
    for node in launchdoc.launch_nodes(os.path.join(pkg_dir, 'launch', launch),
                                       pkg_dir=pkg_dir):
        interface, schema = _launch_interface(node, infos)
        started.append(_Started(node.name, interface, schema, node.conditions,
                                node.full_name, node.remaps, node,
                                node.pkg == 'apf_explorer'))
        if node.pkg == 'apf_explorer' and node.type == 'mission_supervisor':
            supervised = _supervised(pkg_dir, infos, node)
    started += supervised
    out = {}
    for n, node in enumerate(started):
        for i, entry in enumerate(node.interface.with_clock()):
            names = [entry.name] if entry.name else _names_from(entry, node.launched,
                                                                 node.schema)
            for topic in names:
                kind = 'topic' if entry.is_topic else 'service'
                row = out.setdefault((kind, resolve(topic, node.full_name, node.remaps)),
                                     {d: [] for d in DIRECTIONS})
                row[entry.direction].append(Endpoint(node.name, entry, node.schema,
                                                     node.conditions,
                                                     (not node.own, n, i)))
    return out


# -- markdown ----------------------------------------------------------------------------
def _cell(text):
    return (text or '').replace('|', '\\|')


def _side(endpoints, with_rate=False):
    out = []
    for ep in endpoints:
        rate = expand(ep.entry.rate, ep.schema, True) if with_rate else ''
        out.append(ep.label() + (': ' + rate if rate else ''))
    return '<br>'.join(_cell(o) for o in out) or '—'


def _meaning(row):
    """The row's meaning: its publishers' (servers') docs, else its subscribers'."""
    for direction in (PUBLISHES, SERVES, SUBSCRIBES, CALLS):
        docs = []
        for ep in row[direction]:
            doc = expand(ep.entry.doc, ep.schema)
            if doc and doc not in [d for _, d in docs]:
                docs.append((ep.node, doc))
        if len(docs) == 1 and direction in (PUBLISHES, SERVES):
            return docs[0][1]
        if docs:
            return '; '.join('%s: %s' % d for d in docs)
    return ''


def _type(row):
    types = []
    for direction in DIRECTIONS:
        for ep in row[direction]:
            if ep.entry.type != 'any' and ep.entry.type not in types:
                types.append(ep.entry.type)
    return ', '.join(types) or 'any'


def _order(row):
    """A row's place: its first publisher's (server's) rank, then rows that nobody
    publishes by their first subscriber's."""
    for first, directions in enumerate(((PUBLISHES, SERVES), (SUBSCRIBES, CALLS))):
        ranks = [ep.rank for d in directions for ep in row[d]]
        if ranks:
            return (first, min(ranks))
    return (2, ())


def topic_table(g, kind='topic'):
    """Markdown rows: every topic (service) of the graph, its type, who publishes
    (serves) it at which rate, who subscribes to (calls) it, and what it is."""
    first, second = (PUBLISHES, SUBSCRIBES) if kind == 'topic' else (SERVES, CALLS)
    head = ('| topic | type | published by: rate | subscribed by | meaning |'
            if kind == 'topic' else '| service | type | served by | called by | meaning |')
    rows = [head, '|---|---|---|---|---|']
    for (k, name), row in sorted(g.items(), key=lambda item: (_order(item[1]), item[0])):
        if k == kind:
            rows.append('| `%s` | %s | %s | %s | %s |' % (
                name, _type(row), _side(row[first], with_rate=kind == 'topic'),
                _side(row[second]), _cell(_meaning(row))))
    return rows


def _entry_name(entry):
    if entry.names_from:
        return "each of `~%s`" % entry.names_from
    return '`%s`' % entry.name + (' (built: %s)' % entry.built if entry.built else '')


def node_table(info, launched=None):
    """The markdown rows of one node's interface; ``launched``: the LaunchNode that
    starts it in mission.launch (its names are resolved there), or None."""
    iface, schema = info.interface, info.schema
    full = launched.full_name if launched else '/' + iface.node
    remaps = launched.remaps if launched else {}
    rows = ['| | name in the code | resolved | type | rate | meaning |',
            '|---|---|---|---|---|---|']
    for e in iface.with_clock():
        names = [e.name] if e.name else _names_from(e, launched, schema)
        resolved = ', '.join('`%s`' % resolve(n, full, remaps) for n in names) or '(none)'
        doc = expand(e.doc, schema) + (' (%s)' % e.when if e.when else '')
        rows.append('| %s | %s | %s | %s | %s | %s |' % (
            e.direction, _cell(_entry_name(e)), resolved, e.type,
            _cell(expand(e.rate, schema, True)), _cell(doc)))
    return rows


def markdown(pkg_dir=None):
    """docs/topics.md."""
    from apf_explorer import launchdoc
    from apf_explorer.package import package_path
    pkg_dir = pkg_dir or package_path()
    infos = interfaces(pkg_dir)
    g = graph(MISSION_LAUNCH, pkg_dir, infos)
    nodes = launchdoc.launch_nodes(os.path.join(pkg_dir, 'launch', MISSION_LAUNCH),
                                   pkg_dir=pkg_dir)
    launched = {n.type: n for n in nodes if n.pkg == 'apf_explorer'}
    order = [n.type for n in nodes]
    out = ['# Topics and services', '',
           'Generated by `python -m apf_explorer.interfaces --markdown` from each node\'s',
           '`INTERFACE` (`apf_explorer.interfaces`) and the launch files; do not edit by',
           'hand. A unit test holds the declarations to the code: every publisher,',
           'subscriber, service and service call the node modules make, and no other.',
           'Names are resolved as `%s` starts the nodes (with its defaults: the' %
           MISSION_LAUNCH,
           'namespaces and `<remap>`s of the files it includes); rates are nominal, in',
           'simulated time, from the parameters\' defaults (docs/parameters.md). In',
           'brackets after a node: the condition under which it is there.', '',
           '## Every topic of `%s`' % MISSION_LAUNCH, '']
    out += topic_table(g, 'topic')
    out += ['', '## Every service of `%s`' % MISSION_LAUNCH, '']
    out += topic_table(g, 'service')
    out += ['', '## Each node', '']
    for executable, info in sorted(infos.items(), key=lambda item: (
            order.index(item[0]) if item[0] in order else len(order), item[0])):
        where = launched.get(executable)
        if where is None:
            started = 'not started by `%s`' % MISSION_LAUNCH
        elif where.launch == MISSION_LAUNCH:
            started = 'started by `%s`' % MISSION_LAUNCH
        else:
            started = 'started by `%s` through `%s`' % (MISSION_LAUNCH, where.launch)
        out += ['### `%s`' % info.interface.node, '',
                '`nodes/%s` (`%s`), %s.%s' % (
                    executable, info.module, started,
                    ' ' + info.interface.doc if info.interface.doc else ''), '']
        out += node_table(info, where)
        out.append('')
    return '\n'.join(out)


def readme_tables(pkg_dir=None):
    """{region name: markdown} of the README's generated tables."""
    g = graph(MISSION_LAUNCH, pkg_dir)
    return {'topics': '\n'.join(topic_table(g, 'topic')),
            'services': '\n'.join(topic_table(g, 'service'))}


def main(argv=None):
    """Write (``--markdown``) or check (``--check``) docs/topics.md and the README's
    topic and service tables."""
    from apf_explorer.docgen import write_or_check
    from apf_explorer.package import package_path
    pkg_dir = package_path()
    readme = os.path.join(pkg_dir, 'README.md')
    return write_or_check('interfaces', os.path.join(pkg_dir, 'docs', 'topics.md'),
                          markdown(pkg_dir), argv, main.__doc__,
                          regions=[(readme, name, text)
                                   for name, text in readme_tables(pkg_dir).items()])


if __name__ == '__main__':
    sys.exit(main())
