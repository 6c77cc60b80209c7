"""The launch files' ``config:=`` overlay: a YAML whose top-level keys are node names,
each a dict of that node's private parameters, loaded over the package's defaults.

::

    mobile_navigation_node:
      k_a: 1.2          # attractive gain
    sim:
      scan_rate: 20.0

Every launch file takes ``config:=/abs/overlay.yaml``. It first runs
``check_config <launch file> <overlay>`` (a ``<param command=...>``, evaluated while
roslaunch reads the file, before any node starts), then loads the overlay with
``<rosparam command="load">`` at its namespace after everything else, so the overlay's
values win over config/*.yaml and over the launch arguments' values.

What is accepted is read from the launch files themselves (no second list to keep in
step): the nodes are those the launch file starts, through its includes, whatever their
``if``/``unless``; a node's parameters are the keys of the YAML files its ``<node>``
element loads (``$(find apf_explorer)`` and ``$(arg ...)`` defaults resolved) and the
names of its ``<param>`` and ``<rosparam param=...>`` elements. A dict parameter (e.g.
the simulator's ``wheel_pid``) is checked one level further against its default's keys;
a navigation profile (``profiles: {report: {...}}``) accepts the node's own parameters.
"""
import difflib
import os
import sys
import xml.etree.ElementTree as ET

import yaml

from apf_explorer.errors import UserError
from apf_explorer.launchdoc import substitute

PACKAGE = "apf_explorer"


class ConfigError(UserError):
    """The overlay names a node or a parameter the launch does not have."""


def _launch_args(root, pkg_dir):
    args = {}
    for arg in root.iter("arg"):
        default = arg.get("default", arg.get("value"))
        args[arg.get("name")] = None if default is None else substitute(default, args, pkg_dir)
    return args


def _yaml_keys(path):
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError):
        return {}
    return data if isinstance(data, dict) else {}


def _node_params(node, args, pkg_dir):
    """{name: default value or None} of one ``<node>`` element."""
    params = {}
    for child in node:
        if child.tag == "param" and child.get("name"):
            params.setdefault(child.get("name").lstrip("~"), None)
        elif child.tag == "rosparam":
            name = child.get("param") or child.get("ns")
            if child.get("command", "load") == "load" and child.get("file"):
                path = substitute(child.get("file"), args, pkg_dir)
                if path:
                    loaded = _yaml_keys(path)
                    if name:
                        loaded = {name: loaded}
                    for key, value in loaded.items():
                        params[key] = value
            elif name:
                params.setdefault(name.lstrip("~"), None)
    return params


def read_launch(path, pkg_dir, seen=None):
    """{node name: {param: default}} of the nodes ``path`` starts, through its includes
    of this package's launch files."""
    seen = set() if seen is None else seen
    path = os.path.abspath(path)
    if path in seen:
        return {}
    seen.add(path)
    root = ET.parse(path).getroot()
    args = _launch_args(root, pkg_dir)
    nodes = {}
    for element in root.iter():
        if element.tag == "node" and element.get("name"):
            params = nodes.setdefault(element.get("name"), {})
            params.update(_node_params(element, args, pkg_dir))
        elif element.tag == "include":
            included = substitute(element.get("file", ""), args, pkg_dir)
            if included and os.path.isfile(included):
                for name, params in read_launch(included, pkg_dir, seen).items():
                    nodes.setdefault(name, {}).update(params)
    return nodes


def _did_you_mean(name, accepted):
    close = difflib.get_close_matches(str(name), [str(a) for a in accepted], n=1)
    return " (did you mean %r?)" % close[0] if close else ""


def _check_dict(where, overlay, defaults, node_params, top=False):
    for key, value in overlay.items():
        if key not in defaults:
            raise ConfigError("%s has no parameter %r%s; accepted: %s"
                              % (where, key, _did_you_mean(key, defaults),
                                 ", ".join(sorted(map(str, defaults))) or "none"))
        default = defaults[key]
        if isinstance(value, dict) and isinstance(default, dict):
            if top and key == "profiles":
                for profile, entries in value.items():
                    if not isinstance(entries, dict):
                        raise ConfigError("%s parameter profiles/%s=%r: expected a dict of "
                                          "parameters" % (where, profile, entries))
                    _check_dict("%s profile %r" % (where, profile), entries,
                                node_params, node_params)
            else:
                _check_dict("%s parameter %r" % (where, key), value, default, node_params)


def check_overlay(overlay, nodes, launch_name):
    """Raise :class:`ConfigError` unless every node and parameter of ``overlay`` (a
    parsed YAML) is one of ``nodes`` (:func:`read_launch`)."""
    if overlay is None:
        return
    if not isinstance(overlay, dict):
        raise ConfigError("expected a YAML mapping of node names to parameter dicts, got %s"
                          % type(overlay).__name__)
    for name, params in overlay.items():
        if name not in nodes:
            raise ConfigError("%s starts no node %r%s; accepted: %s"
                              % (launch_name, name, _did_you_mean(name, nodes),
                                 ", ".join(sorted(nodes))))
        if not isinstance(params, dict):
            raise ConfigError("node %r: expected a dict of its parameters, got %r"
                              % (name, params))
        _check_dict("node %r" % name, params, nodes[name], nodes[name], top=True)


def load_overlay(path):
    if not os.path.isabs(path):
        raise ConfigError("config:=%s: expected an absolute path (roslaunch loads it "
                          "relative to no folder)" % path)
    try:
        with open(path) as fh:
            return yaml.safe_load(fh)
    except OSError as exc:
        raise ConfigError("config:=%s: %s" % (path, exc.strerror or exc))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = " (line %d)" % (mark.line + 1) if mark is not None else ""
        raise ConfigError("config:=%s: not valid YAML%s" % (path, where))


def check_file(launch, overlay_path, pkg_dir):
    """Check the overlay file for ``launch`` (a file name in the package's launch/ or a
    path); return the parsed overlay."""
    path = launch if os.sep in launch else os.path.join(pkg_dir, "launch", launch)
    overlay = load_overlay(overlay_path)
    check_overlay(overlay, read_launch(path, pkg_dir), os.path.basename(path))
    return overlay


def main(argv=None):
    """``check_config LAUNCH OVERLAY``: print the overlay's path, or one line and exit 2."""
    from apf_explorer.errors import ArgumentParser, run_main

    def run():
        parser = ArgumentParser(prog="config", description=main.__doc__)
        parser.add_argument("launch", help="launch file name (in the package) or path")
        parser.add_argument("overlay", help="absolute path of the overlay YAML")
        args = parser.parse_args(argv)
        import rospkg
        check_file(args.launch, args.overlay, rospkg.RosPack().get_path(PACKAGE))
        sys.stdout.write(args.overlay)     # the value of roslaunch's <param command=...>
    run_main(run, "config")
