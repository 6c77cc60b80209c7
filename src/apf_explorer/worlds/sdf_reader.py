"""Reader of the static subset of SDF (Gazebo .world files) that the simulator builds.

Free of rospy and pybullet: :func:`load_world` reads a world file into the dataclasses of
:mod:`apf_explorer.worlds.model`. Anything outside the subset (worlds/README.md) that
could change geometry is refused: every problem in the input raises
:class:`~apf_explorer.worlds.model.WorldError`, a one-line
``<file>:<line>: <element>: <reason>`` message, never a traceback.

Command line: ``python -m apf_explorer.worlds.sdf_reader FILE`` prints a one-line
summary, or the one-line error and exits with status 2.
"""
import argparse
import math
import os
from collections import Counter
from dataclasses import replace
from xml.parsers import expat

import numpy as np

from apf_explorer.errors import run_main
from apf_explorer.worlds import textures
from apf_explorer.worlds.derived import aruco_markers
from apf_explorer.worlds.model import (APF_PREFIX, ARUCO_ELEMENT, ArucoSpec,
                                       DEFAULT_DICTIONARY, DEFAULT_GRAVITY, DEFAULT_RGBA,
                                       IMAGE_EXTENSIONS, Link, MARKER_MODEL,
                                       MARKER_MODEL_PREFIX, Model, SUPPORTED_VERSIONS,
                                       Shape, TextureSpec, WALL_TEXTURE_SCRIPT, World,
                                       WorldError, ZERO_POSE)

# Children accepted and ignored, per parent element: they do not change geometry.
IGNORED = {
    "world": {"physics", "scene", "light", "gui", "state", "audio", "wind", "atmosphere",
              "spherical_coordinates", "magnetic_field"},
    "model": {"allow_auto_disable", "enable_wind", "self_collide"},
    "link": {"inertial", "self_collide", "gravity", "kinematic", "enable_wind",
             "velocity_decay", "must_be_base_link"},
    "collision": {"surface", "max_contacts", "laser_retro"},
    "visual": {"cast_shadows", "laser_retro", "transparency", "meta"},
    "material": {"specular", "emissive", "lighting", "shader", "double_sided",
                 "render_order"},
    "script": {"uri"},
    "pbr": set(),
    "pbr_workflow": {"roughness", "metalness", "glossiness", "roughness_map",
                     "metalness_map", "glossiness_map", "specular_map", "normal_map",
                     "environment_map", "ambient_occlusion_map", "emissive_map",
                     "light_map"},
}


class _Node:
    """An XML element with the line of its start tag."""
    __slots__ = ("tag", "attrib", "line", "children", "parts")

    def __init__(self, tag, attrib, line):
        self.tag, self.attrib, self.line = tag, attrib, line
        self.children, self.parts = [], []

    @property
    def text(self):
        return "".join(self.parts).strip()


def _parse_xml(path):
    """Parse ``path`` into a _Node tree; WorldError for a missing, unreadable or bad file."""
    try:
        with open(path, "rb") as stream:
            data = stream.read()
    except FileNotFoundError:
        raise WorldError(path, None, None, "no such world file") from None
    except OSError as err:
        raise WorldError(path, None, None,
                         "cannot read world file (%s)" % (err.strerror or err)) from None
    parser = expat.ParserCreate()
    roots, stack = [], []

    def start(tag, attrib):
        node = _Node(tag, attrib, parser.CurrentLineNumber)
        (stack[-1].children if stack else roots).append(node)
        stack.append(node)

    def end(_tag):
        stack.pop()

    def characters(data):
        if stack:
            stack[-1].parts.append(data)

    parser.StartElementHandler, parser.EndElementHandler = start, end
    parser.CharacterDataHandler = characters
    try:
        parser.Parse(data, True)
    except expat.ExpatError as err:
        raise WorldError(path, err.lineno, "XML", "%s (column %d)"
                         % (expat.ErrorString(err.code), err.offset + 1)) from None
    return roots[0]


def _finite(word):
    """float(word) if it is a finite number, else None."""
    try:
        value = float(word)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _short(text, limit=40):
    return repr(text if len(text) <= limit else text[:limit] + "...")


class _Reader:
    """Turns the _Node tree of one file into dataclasses; every refusal is a WorldError."""

    def __init__(self, path):
        self.path = path
        self.base_dir = os.path.dirname(os.path.abspath(path))
        self.uses_apf = False

    def error(self, node, reason):
        return WorldError(self.path, node.line, "<%s>" % node.tag, reason)

    # -- generic helpers

    def children(self, node, handled, ignored=frozenset()):
        """Children of node grouped by tag; refuse any tag neither handled nor ignored.

        Elements with a namespace prefix other than apf: are SDF custom elements of
        someone else and are skipped, as libsdformat does.
        """
        groups = {}
        for child in node.children:
            prefix = child.tag.split(":", 1)[0] if ":" in child.tag else None
            if prefix == APF_PREFIX:
                self.uses_apf = True
            elif prefix is not None:
                continue
            if child.tag in handled:
                groups.setdefault(child.tag, []).append(child)
            elif child.tag not in ignored:
                raise self.error(child, "unsupported element in <%s> (this loader reads the "
                                        "static subset of SDF in worlds/README.md)" % node.tag)
        return groups

    def single(self, node, groups, tag, required=False):
        found = groups.get(tag, [])
        if len(found) > 1:
            raise self.error(found[1], "duplicate element in <%s>" % node.tag)
        if not found and required:
            raise self.error(node, "missing <%s>" % tag)
        return found[0] if found else None

    def name(self, node):
        name = node.attrib.get("name", "").strip()
        if not name:
            raise self.error(node, "missing name attribute")
        return name

    def numbers(self, node, count, meaning):
        """The whitespace-separated numbers of node's text; ``count`` is an int or a set."""
        words = node.text.split()
        counts = count if isinstance(count, (set, frozenset)) else {count}
        if len(words) not in counts:
            raise self.error(node, "expected %s numbers '%s', got %d (%s)"
                             % (" or ".join(str(c) for c in sorted(counts)), meaning,
                                len(words), _short(node.text)))
        values = tuple(_finite(word) for word in words)
        for word, value in zip(words, values):
            if value is None:
                raise self.error(node, "not a finite number: %s" % _short(word))
        return values

    def positive(self, node, count, meaning):
        values = self.numbers(node, count, meaning)
        if min(values) <= 0.0:
            raise self.error(node, "expected positive values, got %s" % _short(node.text))
        return values

    def pose(self, node):
        if node is None:
            return ZERO_POSE
        for attribute in ("frame", "relative_to"):
            if node.attrib.get(attribute, "").strip():
                raise self.error(node, "%s= is not supported: poses are relative to the "
                                       "parent element" % attribute)
        return self.numbers(node, 6, "x y z roll pitch yaw")

    def boolean(self, node, default):
        if node is None:
            return default
        text = node.text.lower()
        if text not in ("true", "1", "false", "0"):
            raise self.error(node, "expected true or false, got %s" % _short(node.text))
        return text in ("true", "1")

    # -- elements

    def world(self, root):
        if root.tag != "sdf":
            raise self.error(root, "root element must be <sdf>")
        version = root.attrib.get("version", "").strip()
        if version not in SUPPORTED_VERSIONS:
            raise self.error(root, "version=%s is not supported (expected one of %s)"
                             % (_short(version), ", ".join(SUPPORTED_VERSIONS)))
        groups = self.children(root, {"world"})
        world = self.single(root, groups, "world", required=True)
        kids = self.children(world, {"gravity", "model"}, IGNORED["world"])
        gravity_node = self.single(world, kids, "gravity")
        gravity = (self.numbers(gravity_node, 3, "x y z") if gravity_node is not None
                   else DEFAULT_GRAVITY)
        models, seen = [], {}
        for node in kids.get("model", []):
            model = self.model(node)
            if model.name in seen:
                raise self.error(node, "duplicate model name %r (first on line %d)"
                                 % (model.name, seen[model.name]))
            seen[model.name] = node.line
            models.append(model)
        if self.uses_apf and "xmlns:" + APF_PREFIX not in root.attrib:
            raise self.error(root, "apf: elements are used but xmlns:%s is not declared"
                             % APF_PREFIX)
        return World(self.path, self.name(world), gravity, models, version)

    def model(self, node):
        name = self.name(node)
        kids = self.children(node, {"static", "pose", "link", ARUCO_ELEMENT}, IGNORED["model"])
        static_node = self.single(node, kids, "static")
        if not self.boolean(static_node, default=False):
            raise self.error(static_node if static_node is not None else node,
                             "model %r is not static: only static models are supported "
                             "(add <static>true</static>)" % name)
        if "link" not in kids:
            raise self.error(node, "model %r has no <link>" % name)
        links = [self.link(link) for link in kids["link"]]
        self.unique(links, "link")
        model = Model(name, self.pose(self.single(node, kids, "pose")), True, links,
                      line=node.line)
        aruco_node = self.single(node, kids, ARUCO_ELEMENT)
        if name.startswith(MARKER_MODEL_PREFIX):
            return self.marker(node, model, aruco_node)
        if aruco_node is not None:
            raise self.error(aruco_node, "only a model named %s<id> can be a marker, not %r"
                             % (MARKER_MODEL_PREFIX, name))
        return model

    def unique(self, items, what):
        seen = set()
        for item in items:
            if item.name in seen:
                raise WorldError(self.path, item.line, "<%s>" % what,
                                 "duplicate %s name %r" % (what, item.name))
            seen.add(item.name)

    def link(self, node):
        kids = self.children(node, {"pose", "collision", "visual"}, IGNORED["link"])
        shapes = [self.shape(child, child.tag == "collision")
                  for child in node.children if child.tag in ("collision", "visual")]
        self.unique([s for s in shapes if s.collision], "collision")
        self.unique([s for s in shapes if s.visual], "visual")
        return Link(self.name(node), self.pose(self.single(node, kids, "pose")), shapes,
                    node.line)

    def shape(self, node, collision):
        handled = {"pose", "geometry"} | (set() if collision else {"material"})
        kids = self.children(node, handled, IGNORED[node.tag])
        geometry = self.geometry(self.single(node, kids, "geometry", required=True))
        rgba, texture = DEFAULT_RGBA, None
        material = self.single(node, kids, "material")
        if material is not None:
            rgba, texture = self.material(material)
        if texture is not None and geometry["kind"] not in ("box", "plane"):
            raise self.error(material, "textures are supported on box and plane geometry "
                                       "only, not %s" % geometry["kind"])
        return Shape(self.name(node), pose=self.pose(self.single(node, kids, "pose")),
                     collision=collision, visual=not collision, rgba=rgba, texture=texture,
                     line=node.line, **geometry)

    def geometry(self, node):
        kinds = {"box": {"size"}, "cylinder": {"radius", "length"}, "sphere": {"radius"},
                 "plane": {"normal", "size"}}
        found = [c for group in self.children(node, set(kinds)).values() for c in group]
        if len(found) != 1:
            raise self.error(node, "expected exactly one of <%s>" % ">, <".join(kinds))
        shape = found[0]
        kids = self.children(shape, kinds[shape.tag])
        fields = {tag: self.single(shape, kids, tag, required=tag != "normal")
                  for tag in kinds[shape.tag]}
        if shape.tag == "box":
            return dict(kind="box", size=self.positive(fields["size"], 3, "x y z"))
        if shape.tag == "cylinder":
            return dict(kind="cylinder", radius=self.positive(fields["radius"], 1, "radius")[0],
                        length=self.positive(fields["length"], 1, "length")[0])
        if shape.tag == "sphere":
            return dict(kind="sphere", radius=self.positive(fields["radius"], 1, "radius")[0])
        normal = (0.0, 0.0, 1.0)
        if fields["normal"] is not None:
            normal = np.array(self.numbers(fields["normal"], 3, "x y z"))
            if np.linalg.norm(normal) < 1e-9:
                raise self.error(fields["normal"], "the normal must not be zero")
            normal = tuple(float(v) for v in normal / np.linalg.norm(normal))
        return dict(kind="plane", normal=normal, size=self.positive(fields["size"], 2, "x y"))

    def material(self, node):
        kids = self.children(node, {"ambient", "diffuse", "script", "pbr"}, IGNORED["material"])
        rgba = DEFAULT_RGBA
        for tag in ("ambient", "diffuse"):           # diffuse wins over ambient
            colour = self.single(node, kids, tag)
            if colour is not None:
                rgba = (self.numbers(colour, {3, 4}, "r g b [a]") + (1.0,))[:4]
                if not all(0.0 <= c <= 1.0 for c in rgba):
                    raise self.error(colour, "colour components must be in 0..1, got %s"
                                     % _short(colour.text))
        textures_found = [t for t in (self.script(self.single(node, kids, "script")),
                                      self.pbr(self.single(node, kids, "pbr"))) if t]
        if len(textures_found) > 1:
            raise self.error(node, "both <script> and <pbr> ask for a texture; keep one")
        return rgba, (textures_found[0] if textures_found else None)

    def script(self, node):
        if node is None:
            return None
        kids = self.children(node, {"name"}, IGNORED["script"])
        name = self.single(node, kids, "name", required=True)
        if name.text != WALL_TEXTURE_SCRIPT:
            raise self.error(name, "unknown material script %s (supported: %s; use <ambient>/"
                                   "<diffuse> for colours)" % (_short(name.text),
                                                               WALL_TEXTURE_SCRIPT))
        return TextureSpec("wall", "tile", tile_size=textures.WALL_TILE_SIZE)

    def pbr(self, node):
        if node is None:
            return None
        kids = self.children(node, {"metal", "specular"}, IGNORED["pbr"])
        workflows = kids.get("metal", []) + kids.get("specular", [])
        if len(workflows) != 1:
            raise self.error(node, "expected exactly one of <metal>, <specular>")
        workflow = workflows[0]
        wkids = self.children(workflow, {"albedo_map"}, IGNORED["pbr_workflow"])
        albedo = self.single(workflow, wkids, "albedo_map")
        if albedo is None:
            return None
        uri = albedo.text
        if uri.startswith("file://"):
            uri = uri[len("file://"):]
        elif "://" in uri:
            raise self.error(albedo, "only file paths are supported, not %s" % _short(uri))
        path = os.path.normpath(os.path.join(self.base_dir, uri))
        if not uri.lower().endswith(IMAGE_EXTENSIONS):
            raise self.error(albedo, "expected an image file (%s), got %s"
                             % (" ".join(IMAGE_EXTENSIONS), _short(uri)))
        if not os.path.isfile(path):
            raise self.error(albedo, "no such image file %s" % _short(path, 80))
        return TextureSpec("file", "stretch", path=path)

    def marker(self, node, model, aruco_node):
        """Check a model named aruco_<id> and give its plate the marker texture."""
        match = MARKER_MODEL.match(model.name)
        if match is None:
            raise self.error(node, "model %r: names starting with %s are ArUco markers and "
                                   "must be %s<id>" % (model.name, MARKER_MODEL_PREFIX,
                                                       MARKER_MODEL_PREFIX))
        spec = ArucoSpec(int(match.group(1)), line=node.line)
        if aruco_node is not None:
            spec = self.aruco_attributes(aruco_node, spec)
        size = textures.dictionary_size(spec.dictionary)
        if spec.id >= size:
            raise self.error(node, "marker id %d is outside %s (ids 0..%d)"
                             % (spec.id, spec.dictionary, size - 1))
        visuals = [s for link in model.links for s in link.shapes if s.visual]
        if len(model.links) != 1 or len(visuals) != 1 or visuals[0].kind != "box":
            raise self.error(node, "marker model %r must have one link with one box "
                                   "<visual>, the plate" % model.name)
        plate = visuals[0]
        depth, width, height = plate.size
        if not depth < min(width, height):
            raise WorldError(self.path, plate.line, "<visual>", "the marker plate must be "
                             "thinnest along its local x (the facing axis), size %s"
                             % " ".join("%g" % v for v in plate.size))
        if spec.size > min(width, height):
            raise self.error(aruco_node if aruco_node is not None else node,
                             "marker size %g does not fit on the %g x %g plate"
                             % (spec.size, width, height))
        if plate.texture is not None:
            raise WorldError(self.path, plate.line, "<visual>",
                             "the marker plate gets the marker texture; remove its texture")
        link = model.links[0]
        shapes = [replace(s, texture=TextureSpec("aruco", "front", aruco=spec))
                  if s is plate else s for s in link.shapes]
        return replace(model, links=[replace(link, shapes=shapes)], aruco=spec)

    def aruco_attributes(self, node, spec):
        if node.children or node.text:
            raise self.error(node, "takes attributes only (size, dictionary)")
        unknown = sorted(set(node.attrib) - {"size", "dictionary"})
        if unknown:
            raise self.error(node, "unknown attribute %s (expected size, dictionary)"
                             % unknown[0])
        dictionary = node.attrib.get("dictionary", spec.dictionary).strip()
        if dictionary not in textures.dictionary_names():
            raise self.error(node, "unknown dictionary %s (OpenCV names such as %s)"
                             % (_short(dictionary), DEFAULT_DICTIONARY))
        size = spec.size
        if "size" in node.attrib:
            size = _finite(node.attrib["size"])
            if size is None or size <= 0.0:
                raise self.error(node, "size must be a positive number [m], got %s"
                                 % _short(node.attrib["size"]))
        return replace(spec, dictionary=dictionary, size=size, line=node.line)


def load_world(path):
    """Read the SDF world file ``path`` into a :class:`World`; WorldError if refused."""
    path = os.fspath(path)
    return _Reader(path).world(_parse_xml(path))


def summary(world):
    """One line describing a loaded world."""
    shapes = Counter(p.shape.kind for p in world.placed_shapes())
    markers = [m.id for m in aruco_markers(world)]
    return "%s: world %r (SDF %s): %d models, %d shapes (%s); markers %s" % (
        world.path, world.name, world.version, len(world.models), sum(shapes.values()),
        ", ".join("%s %d" % kv for kv in sorted(shapes.items())),
        ", ".join(str(i) for i in markers) or "none")


def main(argv=None):
    """Check a world file: print its summary, or the one-line error (exit status 2)."""
    parser = argparse.ArgumentParser(prog="python -m apf_explorer.worlds.sdf_reader",
                                     description="Check an SDF world file for the simulator.")
    parser.add_argument("file", help="the .world file")
    args = parser.parse_args(argv)
    print(summary(load_world(args.file)))
    return 0


if __name__ == "__main__":
    run_main(main, "apf_explorer.worlds.sdf_reader")
