"""Each node's parameter schema (apf_explorer.paramschema) against what it is written
from and checked against: the config files the launch files load, the URDF, the
generated docs."""
import dataclasses
import os
import re

import pytest
import yaml

from apf_explorer import paramschema
from apf_explorer.launchconfig import read_launch
from apf_explorer.navigation import node as navnode
from apf_explorer.navigation.apf import ApfGains
from apf_explorer.navigation.controller import IoLinController
from apf_explorer.params import ParamError
from apf_explorer.paramschema import FrameId, Param, Schema
from apf_explorer.robotgeometry import NOMINAL, WHEEL_RADIUS, WHEEL_SEPARATION, package_geometry

from navconfig import yaml_store

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SCHEMAS = paramschema.schemas()
BY_NODE = {s.node: s for s in SCHEMAS}
LAUNCHED = read_launch(os.path.join(ROOT, "launch", "mission.launch"), ROOT)
#: a key of a config file with its comment: ``key: value   # [unit] doc``
KEY = re.compile(r"^(\s*)([A-Za-z_]\w*):([^#]*)(?:#\s*(?:\[([^\]]*)\])?(.*))?")


def flat(params, sections=()):
    """A node's {param: value} from read_launch, dict parameters as 'dict/key'."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict) and key not in sections:
            out.update({"%s/%s" % (key, k): v for k, v in flat(value).items()})
        else:
            out[key] = value
    return out


def yaml_comments(path):
    """{key ('dict/key' for nested keys): (the unit in brackets opening its comment, or '',
    the comment's text after it)}. A comment goes on over the comment-only lines that
    follow the key's line indented (a comment line at column 0 stands on its own)."""
    comments, stack, last = {}, [], None
    with open(path) as fh:
        for line in fh:
            stripped = line.strip()
            if stripped.startswith("#") and last is not None and line[0].isspace():
                unit, text = comments[last]
                comments[last] = (unit, (text + " " + stripped[1:].strip()).strip())
                continue
            last = None
            match = KEY.match(line)
            if not match:
                continue
            indent, key, value, unit, text = match.groups()
            while stack and stack[-1][0] >= len(indent):
                stack.pop()
            name = "/".join([k for _, k in stack] + [key])
            comments[name] = (unit or "", (text or "").strip())
            last = name
            if not value.strip():
                stack.append((len(indent), key))
    return comments


def test_every_node_with_parameters_has_a_schema():
    assert set(BY_NODE) >= {"odometry", "mobile_navigation_node"}
    assert set(BY_NODE) <= set(LAUNCHED)


@pytest.mark.parametrize("schema", SCHEMAS, ids=lambda s: s.node)
def test_the_config_files_hold_the_schema_s_defaults_and_nothing_else(schema):
    """Both directions: every key the launch loads or sets for the node is a parameter
    (or section) of the schema, every parameter of the schema is in the config file
    unless marked in_yaml=False, and the file's value is the schema's default."""
    launched = flat(LAUNCHED[schema.node], schema.sections)
    unknown = set(launched) - set(schema.names) - set(schema.sections)
    assert not unknown, "not in %s's SCHEMA: %s" % (schema.node, sorted(unknown))
    in_yaml = {k: v for k, v in launched.items() if v is not None}
    missing = {p.name for p in schema if p.in_yaml} - set(in_yaml)
    assert not missing, "not in %s: %s" % (", ".join(schema.config), sorted(missing))
    differ = {k: (schema[k].default, v) for k, v in in_yaml.items()
              if k in schema.names and schema[k].default != v}
    assert not differ, "(schema default, config value): %s" % differ
    assert all(isinstance(v, type(schema[k].default)) for k, v in in_yaml.items()
               if k in schema.names)


@pytest.mark.parametrize("schema", SCHEMAS, ids=lambda s: s.node)
def test_the_config_files_write_the_schema_s_units(schema):
    for config in schema.config:
        comments = yaml_comments(os.path.join(ROOT, config))
        differ = {k: (schema[k].unit, u) for k, (u, _) in comments.items()
                  if k in schema.names and schema[k].unit != u}
        assert not differ, "%s (schema unit, [unit] of the comment): %s" % (config, differ)


@pytest.mark.parametrize("schema", SCHEMAS, ids=lambda s: s.node)
def test_the_config_files_comments_open_with_the_schema_s_doc(schema):
    """A key's comment is ``# [unit] doc`` and then, if need be, why the value is what it
    is: the doc the docs/parameters.md table shows is written once, in the schema."""
    def words(text):
        return " ".join(text.split())
    for config in schema.config:
        comments = yaml_comments(os.path.join(ROOT, config))
        differ = {}
        for key, (_, text) in comments.items():
            if key not in schema.names:
                continue
            doc, text = words(schema[key].doc), words(text)
            if not (text == doc or text.startswith(doc) and text[len(doc)] in " ;:,.("):
                differ[key] = (doc, text)
        assert not differ, "%s (schema doc, comment): %s" % (config, "\n".join(
            "%s:\n  %s\n  %s" % (k, d, t) for k, (d, t) in sorted(differ.items())))


@pytest.mark.parametrize("schema", SCHEMAS, ids=lambda s: s.node)
def test_every_default_is_accepted_and_a_value_of_the_wrong_type_is_one_line(schema):
    assert schema.read(lambda name, default: default) == schema.defaults()
    for param in schema:
        if param.kind is None:
            continue
        with pytest.raises(ParamError) as err:
            schema.read(lambda name, default: {"x": 1} if name == "~" + param.name
                        else default)
        message = str(err.value)
        assert message.startswith("parameter ~%s=" % param.name) and "\n" not in message


def test_bounds_are_checked_with_one_line_naming_the_parameter_and_the_bound():
    schema = Schema("n", "config/n.yaml", [
        Param("rate", 10.0, float, "Hz", "loop rate", above=0),
        Param("fraction", 0.5, float, "-", "a share", minimum=0.0, maximum=1.0),
        Param("mode", "a", str, "", "a mode", choices=("a", "b")),
        Param("frame", "odom", FrameId, "", "a frame")])
    for name, value, expected in (("rate", 0.0, "expected > 0"),
                                  ("fraction", 1.5, "expected <= 1.0"),
                                  ("fraction", -0.1, "expected >= 0.0"),
                                  ("mode", "c", "expected one of 'a', 'b'"),
                                  ("frame", "/odom", "expected a tf2 frame id")):
        with pytest.raises(ParamError) as err:
            schema.read(lambda n, d: value if n == "~" + name else d)
        assert str(err.value).startswith("parameter ~%s=%r: %s" % (name, value, expected))
    assert [p.bounds() for p in schema] == ["> 0", "0.0 .. 1.0", "a, b", ""]
    with pytest.raises(ParamError):
        Param("bad", -1.0, float, "", "a default outside its bounds", minimum=0.0)


def test_values_read_as_attributes_and_by_group():
    schema = Schema("n", "c.yaml", [Param("a", 1.0, group="g"), Param("b", 2, int)])
    values = schema.read(lambda n, d: d)
    assert values.a == 1.0 and values["b"] == 2 and values.group("g") == {"a": 1.0}


def test_the_cores_nominal_geometry_is_the_urdf_s():
    """NOMINAL (the default of the rospy-free cores) against the package URDF; the nodes'
    ~wheel_radius / ~wheel_separation are the one declaration, 0 = robot_description's
    (apf_explorer.robotgeometry.robot_geometry; test_robotgeometry)."""
    urdf = package_geometry()
    assert (NOMINAL.radius, NOMINAL.separation) == pytest.approx((urdf.radius, urdf.separation))
    assert (IoLinController().wheel_radius, IoLinController().wheel_separation) == (
        NOMINAL.radius, NOMINAL.separation)
    for node in ("odometry", "mobile_navigation_node"):
        for declared in (WHEEL_RADIUS, WHEEL_SEPARATION):
            param = BY_NODE[node][declared.name]
            assert dataclasses.replace(param, group=None) == declared
            assert param.default == 0.0


def test_the_report_profile_holds_the_report_s_apf_gains():
    """ApfGains' defaults are the report's (section 6.1.4); profile report gives them."""
    report = dataclasses.asdict(ApfGains())
    gains = navnode.read_params(yaml_store("report"))["gains"]
    for key in ("k_a", "k_r", "k_d", "eta_0", "gamma", "sector", "switch_radius", "dt",
                "max_speed", "lm_force", "lm_potential"):
        assert gains[key] == pytest.approx(report[key]), key


def test_the_profiles_name_only_parameters_of_the_schema():
    profiles = yaml.safe_load(open(os.path.join(ROOT, "config", "navigation.yaml")))["profiles"]
    schema = BY_NODE["mobile_navigation_node"]
    for name, entries in profiles.items():
        assert set(entries) <= set(schema.names), name
        for key, value in entries.items():
            schema[key].check(value)


@pytest.mark.parametrize("schema", SCHEMAS, ids=lambda s: s.node)
def test_the_node_class_docstring_lists_every_parameter(schema):
    docs = [c.__doc__ for m in paramschema.NODE_MODULES
            for c in vars(__import__(m, fromlist=["*"])).values()
            if isinstance(c, type) and c.__doc__ and "declared in ``SCHEMA``" in c.__doc__
            and getattr(__import__(m, fromlist=["*"]), "SCHEMA", None) is schema]
    assert len(docs) == 1
    assert all("``~%s``" % name in docs[0] for name in schema.names)


def test_docs_parameters_md_is_up_to_date():
    with open(os.path.join(ROOT, "docs", "parameters.md")) as fh:
        assert fh.read() == paramschema.markdown(), \
            "run: python -m apf_explorer.paramschema --markdown"
