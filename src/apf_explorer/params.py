"""Checked parameter reading shared by every node.

A node reads each private parameter through :func:`checked`, which validates type and
range and raises :class:`ParamError` with a one-line message naming the parameter and
what is accepted. Node entry points catch :class:`apf_explorer.errors.UserError`
(ParamError is one) and exit non-zero with that line, never a traceback.
"""
import math

from apf_explorer.errors import UserError


class ParamError(UserError):
    """A parameter has a value the node cannot accept."""


def check_value(name, value, kind=float, minimum=None, maximum=None, choices=None,
                allow_equal_min=True):
    """Validate ``value`` for parameter ``name``; return it converted to ``kind``.

    kind: float, int, bool, str or list. Ints are accepted for floats; bools are never
    accepted as numbers. ``choices`` restricts to a set of values.
    """
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError("parameter %s=%r: expected a number" % (name, value))
        value = float(value)
        if not math.isfinite(value):
            raise ParamError("parameter %s=%r: expected a finite number" % (name, value))
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamError("parameter %s=%r: expected an integer" % (name, value))
    elif kind is bool:
        if not isinstance(value, bool):
            raise ParamError("parameter %s=%r: expected true or false" % (name, value))
    elif kind is str:
        if not isinstance(value, str):
            raise ParamError("parameter %s=%r: expected a string" % (name, value))
    elif kind is list:
        if not isinstance(value, (list, tuple)):
            raise ParamError("parameter %s=%r: expected a list" % (name, value))
        value = list(value)
    if choices is not None and value not in choices:
        raise ParamError("parameter %s=%r: expected one of %s"
                         % (name, value, ", ".join(repr(c) for c in choices)))
    if minimum is not None:
        if value < minimum or (not allow_equal_min and value == minimum):
            raise ParamError("parameter %s=%r: expected %s %s"
                             % (name, value, ">=" if allow_equal_min else ">", minimum))
    if maximum is not None and value > maximum:
        raise ParamError("parameter %s=%r: expected <= %s" % (name, value, maximum))
    return value


def checked(get_param, name, default, kind=float, **limits):
    """Read ``name`` with ``get_param(name, default)`` (e.g. rospy.get_param) and check it."""
    return check_value(name, get_param(name, default), kind, **limits)


def positive(get_param, name, default, kind=float):
    """Shorthand for a strictly positive number."""
    return checked(get_param, name, default, kind, minimum=0, allow_equal_min=False)


def frame_id(get_param, name, default):
    """A tf2 frame id parameter: not empty, no leading '/', no spaces."""
    value = checked(get_param, name, default, str)
    if not value or value.startswith('/') or value.strip() != value or ' ' in value:
        raise ParamError("parameter %s=%r: expected a tf2 frame id (not empty, no "
                         "leading '/', no spaces)" % (name, value))
    return value
