"""docs/launch.md: every launch file's arguments, from the launch files themselves.

``python -m apf_explorer.launchdoc --markdown`` writes it, ``--check`` exits 1 when it
is stale (a unit test runs the check). An argument is a user's when it has a
``default`` (one with a fixed ``value`` is the file's own); its meaning is its ``doc``
attribute. :func:`launch_args` is also what the README's launch table is held to.

:func:`launch_nodes` reads what a launch file starts, through its includes: each node's
name, namespace, remaps and parameters with the arguments' defaults (and the values the
includes pass) substituted, and the ``if``/``unless`` conditions it stands under
(apf_explorer.interfaces resolves the topics of docs/topics.md with it). rospy-free.
"""
import dataclasses
import os
import re
import sys
import xml.etree.ElementTree as ET

from apf_explorer.package import package_path

#: the order of the page (the README's): the mission first, the pieces after
ORDER = ("mission.launch", "mission_core.launch", "navigation.launch", "sim.launch",
         "robot_description.launch", "odometry.launch", "mapping.launch", "aruco.launch")


def launch_args(path):
    """[(name, default, doc)] of the user arguments of launch file ``path``, in file
    order (the top-level <arg> elements with a ``default``)."""
    root = ET.parse(path).getroot()
    return [(a.get("name"), a.get("default"), " ".join((a.get("doc") or "").split()))
            for a in root.findall("arg") if a.get("default") is not None]


@dataclasses.dataclass
class LaunchNode:
    """One ``<node>`` a launch file starts. ns: its namespace, '/'-terminated; remaps:
    {from: to} as written (outer scopes first); params: {name: value} of its ``<param
    value=...>`` and ``<rosparam param=...>`` text (None where a substitution could not
    be made; of two with one name, whatever their conditions, the last); args: its ``args`` attribute; conditions: the
    ``if``/``unless`` attributes, as written, of the node and of the groups and includes
    around it that do not hold with the defaults; enabled: whether it starts with the
    defaults (None: a condition could not be evaluated); launch: the file it is in."""
    name: str
    pkg: str
    type: str
    ns: str
    remaps: dict
    params: dict
    args: str
    conditions: tuple
    enabled: object
    launch: str

    @property
    def full_name(self):
        return self.ns + self.name


_SUBST = re.compile(r"\$\((\w+)\s*([^)]*)\)")


def substitute(text, args, pkg_dir):
    """``text`` with roslaunch's ``$(arg X)``, ``$(find apf_explorer)`` and a whole-value
    ``$(eval EXPR)`` (EXPR over the arguments, as roslaunch evaluates it) substituted;
    None when anything else is left or cannot be evaluated."""
    if text is None:
        return None
    stripped = text.strip()
    if stripped.startswith("$(eval ") and stripped.endswith(")"):
        names = {k: v for k, v in args.items() if v is not None}
        names.update(true=True, false=False, arg=lambda n: args[n])
        try:
            return str(eval(stripped[7:-1], {"__builtins__": {}}, names))
        except Exception:                          # an argument without a value, ...
            return None
    unresolved = []

    def sub(match):
        kind, value = match.group(1), match.group(2).strip()
        if kind == "find" and value == "apf_explorer":
            return pkg_dir
        if kind == "arg" and args.get(value) is not None:
            return args[value]
        unresolved.append(match.group(0))
        return ""
    out = _SUBST.sub(sub, text)
    return None if unresolved else out


def _holds(element, args, pkg_dir):
    """(condition text or None, whether it holds: True, False or None = unknown)."""
    for attr, wanted in (("if", True), ("unless", False)):
        text = element.get(attr)
        if text is None:
            continue
        value = substitute(text, args, pkg_dir)
        truth = {"true": True, "1": True, "false": False, "0": False}.get(
            (value or "").strip().lower())
        return '%s="%s"' % (attr, text), None if truth is None else truth == wanted
    return None, True


def _join_ns(ns, child):
    if not child:
        return ns
    ns = child if child.startswith("/") else ns + child
    return ns if ns.endswith("/") else ns + "/"


def launch_nodes(path, args=None, pkg_dir=None, _scope=None):
    """Every :class:`LaunchNode` launch file ``path`` starts, through its includes of
    files that exist, whatever their conditions (each node says which it stands under).
    ``args``: {name: value} given to the file (an include's ``<arg value=...>``)."""
    pkg_dir = pkg_dir or package_path()
    ns, remaps, conditions, enabled = _scope or ("/", {}, (), True)
    root = ET.parse(path).getroot()
    given = dict(args or {})
    values = {}
    passing = {a for inc in root.iter("include") for a in inc.findall("arg")}
    for arg in root.iter("arg"):
        if arg in passing:             # a value for an include, not this file's own
            continue
        name = arg.get("name")
        if arg.get("value") is not None:
            values[name] = substitute(arg.get("value"), values, pkg_dir)
        elif name in given:
            values[name] = given[name]
        else:
            values[name] = substitute(arg.get("default"), values, pkg_dir)
    found = []

    def walk(element, ns, remaps, conditions, enabled):
        remaps = dict(remaps)
        for child in element:
            if child.tag in ("node", "group", "include"):
                text, holds = _holds(child, values, pkg_dir)
                sub_conditions = conditions + ((text,) if text and holds is not True else ())
                sub_enabled = _both(enabled, holds)
            if child.tag == "remap":
                remaps[substitute(child.get("from"), values, pkg_dir)] = \
                    substitute(child.get("to"), values, pkg_dir)
            elif child.tag == "group":
                walk(child, _join_ns(ns, substitute(child.get("ns"), values, pkg_dir)),
                     remaps, sub_conditions, sub_enabled)
            elif child.tag == "include":
                included = substitute(child.get("file"), values, pkg_dir)
                if included and os.path.isfile(included):
                    passed = {a.get("name"): substitute(a.get("value"), values, pkg_dir)
                              for a in child.findall("arg")}
                    found.extend(launch_nodes(
                        included, passed, pkg_dir,
                        (_join_ns(ns, substitute(child.get("ns"), values, pkg_dir)), remaps,
                         sub_conditions, sub_enabled)))
            elif child.tag == "node":
                own = dict(remaps)
                params = {}
                for item in child:
                    if item.tag == "remap":
                        own[substitute(item.get("from"), values, pkg_dir)] = \
                            substitute(item.get("to"), values, pkg_dir)
                    elif item.tag == "param" and item.get("name"):
                        params[item.get("name")] = substitute(item.get("value"), values,
                                                              pkg_dir)
                    elif item.tag == "rosparam" and item.get("param"):
                        text = item.text or ""
                        params[item.get("param")] = (substitute(text, values, pkg_dir)
                                                     if item.get("subst_value") == "true"
                                                     else text)
                found.append(LaunchNode(
                    child.get("name"), child.get("pkg"), child.get("type"),
                    _join_ns(ns, substitute(child.get("ns"), values, pkg_dir)), own, params,
                    substitute(child.get("args", ""), values, pkg_dir) or "",
                    sub_conditions, sub_enabled, os.path.basename(path)))
    walk(root, ns, remaps, conditions, enabled)
    return found


def _both(a, b):
    """Three-valued and: False if either is False, else None if either is unknown."""
    if a is False or b is False:
        return False
    return None if a is None or b is None else True


def launch_files(launch_dir=None):
    """The package's launch files, in :data:`ORDER` then by name."""
    launch_dir = launch_dir or os.path.join(package_path(), "launch")
    names = sorted(n for n in os.listdir(launch_dir) if n.endswith(".launch"))
    ranked = sorted(names, key=lambda n: (ORDER.index(n) if n in ORDER else len(ORDER), n))
    return [os.path.join(launch_dir, n) for n in ranked]


def _cell(text):
    return text.replace("|", "\\|") if text else ""


def markdown(launch_dir=None):
    out = ["# Launch files and their arguments", "",
           "Generated by `python -m apf_explorer.launchdoc --markdown` from the `<arg>`",
           "elements of `launch/*.launch` (their `default` and `doc`); do not edit by hand.",
           "Give an argument as `name:=value` after `roslaunch apf_explorer FILE`; every",
           "launch also takes `config:=overlay.yaml` (README, Configuration from the launch).",
           ""]
    for path in launch_files(launch_dir):
        args = launch_args(path)
        out.append("## `%s`" % os.path.basename(path))
        out.append("")
        if not args:
            out.append("No arguments.")
            out.append("")
            continue
        out.append("| argument | default | meaning |")
        out.append("|---|---|---|")
        for name, default, doc in args:
            out.append("| `%s` | %s | %s |" % (name, "`%s`" % default if default else "(empty)",
                                              _cell(doc)))
        out.append("")
    return "\n".join(out)


def main(argv=None):
    """Write (``--markdown``) or check (``--check``) docs/launch.md."""
    from apf_explorer.docgen import write_or_check
    return write_or_check("launchdoc", os.path.join(package_path(), "docs", "launch.md"),
                          markdown(), argv, main.__doc__)


if __name__ == "__main__":
    sys.exit(main())
