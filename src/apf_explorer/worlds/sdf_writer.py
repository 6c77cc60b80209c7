"""Writer of SDF 1.6 for any :class:`~apf_explorer.worlds.model.World` of the reader's
subset (:func:`world_to_sdf`): what :func:`apf_explorer.worlds.sdf_reader.load_world`
reads back is the same world. Same world, same bytes.
"""
import os
from xml.sax.saxutils import escape, quoteattr

from apf_explorer.worlds.model import WALL_TEXTURE_SCRIPT

APF_NAMESPACE = "https://github.com/apf-explorer/sdf"


def _num(v):
    text = "%.10g" % float(v)
    return "0" if text in ("-0", "0") else text


def _nums(values):
    return " ".join(_num(v) for v in values)


def _geometry(shape):
    if shape.kind == "box":
        body = "<box><size>%s</size></box>" % _nums(shape.size)
    elif shape.kind == "cylinder":
        body = "<cylinder><radius>%s</radius><length>%s</length></cylinder>" % (
            _num(shape.radius), _num(shape.length))
    elif shape.kind == "sphere":
        body = "<sphere><radius>%s</radius></sphere>" % _num(shape.radius)
    else:
        body = "<plane><normal>%s</normal><size>%s</size></plane>" % (
            _nums(shape.normal), _nums(shape.size))
    return "<geometry>%s</geometry>" % body


def _material(shape, indent):
    lines = [indent + "<material>"]
    tex = shape.texture
    if tex is not None and tex.kind == "wall":
        lines.append(indent + "  <script><name>%s</name></script>" % WALL_TEXTURE_SCRIPT)
    elif tex is not None and tex.kind == "file":
        lines.append(indent + "  <pbr><metal><albedo_map>%s</albedo_map></metal></pbr>"
                     % escape(os.path.abspath(tex.path)))
    colour = _nums(shape.rgba)
    lines.append(indent + "  <ambient>%s</ambient>" % colour)
    lines.append(indent + "  <diffuse>%s</diffuse>" % colour)
    lines.append(indent + "</material>")
    return lines


def _pose_line(pose, indent):
    if all(abs(v) == 0.0 for v in pose):
        return []
    return [indent + "<pose>%s</pose>" % _nums(pose)]


def world_to_sdf(world, comment=None):
    """SDF 1.6 text of a world of the loader's subset (lights, physics etc. are not kept:
    the loader ignores them)."""
    out = ['<?xml version="1.0"?>']
    if comment:
        out.append("<!--\n  %s\n-->" % escape(comment).replace("--", "- -").replace(
            "\n", "\n  "))
    out.append('<sdf version="1.6" xmlns:apf=%s>' % quoteattr(APF_NAMESPACE))
    out.append("  <world name=%s>" % quoteattr(world.name))
    out.append("    <gravity>%s</gravity>" % _nums(world.gravity))
    for model in world.models:
        out.append("    <model name=%s>" % quoteattr(model.name))
        out.append("      <static>true</static>")
        if model.aruco is not None:
            out.append('      <apf:aruco size="%s" dictionary=%s/>'
                       % (_num(model.aruco.size), quoteattr(model.aruco.dictionary)))
        out += _pose_line(model.pose, "      ")
        for link in model.links:
            out.append("      <link name=%s>" % quoteattr(link.name))
            out += _pose_line(link.pose, "        ")
            for shape in link.shapes:
                tag = "collision" if shape.collision else "visual"
                out.append("        <%s name=%s>" % (tag, quoteattr(shape.name)))
                out += _pose_line(shape.pose, "          ")
                out.append("          " + _geometry(shape))
                if shape.visual:
                    out += _material(shape, "          ")
                out.append("        </%s>" % tag)
            out.append("      </link>")
        out.append("    </model>")
    out.append("  </world>")
    out.append("</sdf>")
    return "\n".join(out) + "\n"
