"""One declaration per node parameter: name, default, type, bounds, unit and doc.

A node module declares its private parameters once, as a :class:`Schema` of
:class:`Param`::

    SCHEMA = Schema('odometry', 'config/odometry.yaml', [
        Param('rate', 200.0, float, 'Hz', "loop rate in simulated time", above=0),
        Param('yaw_source', 'imu', str, '', "imu | encoders", choices=('imu', 'encoders')),
        ...])

and reads them all in one call, ``values = SCHEMA.read(rospy.get_param)``: every value
checked by :func:`apf_explorer.params.check_value` (a bad one raises
:class:`~apf_explorer.params.ParamError`, one line naming it and what is accepted), the
result a dict that also reads as attributes (``values.rate``). What is then derived from
the values (a conversion, a check across parameters) stays in the node.

The same declaration is what the rest is generated from or checked against:

- the node's parameter list in its class docstring (:meth:`Schema.document`);
- ``docs/parameters.md``, written by ``python -m apf_explorer.paramschema --markdown``
  (``--check`` says whether the file is up to date), linked from the README;
- ``config/*.yaml``: a unit test holds every default and unit (the ``# [unit]`` of a
  key's comment) against the YAML the launch files load, in both directions.
"""
import dataclasses
import math
import sys

from apf_explorer.params import ParamError, check_value


class FrameId(str):
    """The kind of a tf2 frame id parameter: a string, not empty, no leading '/', no
    spaces."""


class OptionalFrameId(str):
    """The kind of a frame id parameter that may be empty ('' = a frame found otherwise):
    no leading '/', no spaces."""


#: kind -> the name the docs give it
KIND_NAMES = {float: 'float', int: 'int', bool: 'bool', str: 'str', list: 'list',
              FrameId: 'frame id', OptionalFrameId: 'frame id or ""', None: 'any'}


@dataclasses.dataclass
class Param:
    """One private parameter.

    name: without '~' ('wheel_pid/p' for a key of a dict parameter); default: the value
    without the YAML (and the YAML's value: a test checks they agree); kind: float, int,
    bool, str, list, :class:`FrameId`, :class:`OptionalFrameId` or None (any value: the
    node checks it); unit: as
    the YAML's comment writes it in brackets ('' = none); doc: one sentence. Bounds:
    minimum / maximum (inclusive), above (exclusive lower bound), choices. in_yaml: False
    for a parameter no config file sets (a launch ``<param>`` or the code's default
    only). group: the name of the part of the node the parameter configures
    (:meth:`Values.group`).
    """
    name: str
    default: object
    kind: object = float
    unit: str = ''
    doc: str = ''
    minimum: object = None
    maximum: object = None
    above: object = None
    choices: tuple = None
    in_yaml: bool = True
    group: str = None

    def __post_init__(self):
        if self.minimum is not None and self.above is not None:
            raise ValueError("parameter %s: give minimum or above, not both" % self.name)
        if self.kind not in KIND_NAMES:
            raise ValueError("parameter %s: unknown kind %r" % (self.name, self.kind))
        if self.choices is not None:
            self.choices = tuple(self.choices)
        self.check(self.default)     # a declaration with a bad default fails at import

    def check(self, value, prefix='~'):
        """``value`` checked and converted, or :class:`ParamError` (one line)."""
        name = prefix + self.name
        if self.kind is None:
            return value
        if self.kind is FrameId:
            value = check_value(name, value, str)
            if not value or value.startswith('/') or value.strip() != value or ' ' in value:
                raise ParamError("parameter %s=%r: expected a tf2 frame id (not empty, no "
                                 "leading '/', no spaces)" % (name, value))
            return value
        if self.kind is OptionalFrameId:
            value = check_value(name, value, str)
            if value.startswith('/') or value.strip() != value or ' ' in value:
                raise ParamError("parameter %s=%r: expected a tf2 frame id (no leading '/', "
                                 "no spaces) or ''" % (name, value))
            return value
        if self.above is not None:
            return check_value(name, value, self.kind, self.above, self.maximum,
                               self.choices, allow_equal_min=False)
        return check_value(name, value, self.kind, self.minimum, self.maximum, self.choices)

    def grouped(self, group):
        """This parameter (the same declaration) in ``group``."""
        return dataclasses.replace(self, group=group)

    def bounds(self):
        """The accepted values in words, e.g. '> 0', '0 .. 1', 'imu, encoders'."""
        if self.choices is not None:
            return ', '.join(_text(c) for c in self.choices)
        low = ('> %s' % _text(self.above) if self.above is not None else
               '>= %s' % _text(self.minimum) if self.minimum is not None else None)
        high = '<= %s' % _text(self.maximum) if self.maximum is not None else None
        if self.minimum is not None and high:
            return '%s .. %s' % (_text(self.minimum), _text(self.maximum))
        return ', '.join(b for b in (low, high) if b)


def _text(value):
    """A value as the docs (and YAML) write it."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        turns = value / math.pi
        if value and abs(turns) <= 4 and turns == round(turns):
            return '%spi' % ('' if turns == 1 else '-' if turns == -1 else '%d ' % turns)
        return repr(value)
    if isinstance(value, str):
        return '"%s"' % value if value == '' or value != value.strip() else value
    return repr(value)


class Values(dict):
    """The values a :class:`Schema` read: a dict whose keys also read as attributes."""

    def __init__(self, items=(), schema=None):
        super().__init__(items)
        self._schema = schema

    def group(self, name):
        """{parameter: value} of the parameters declared in group ``name``."""
        return {p.name: self[p.name] for p in self._schema if p.group == name}

    def __getattr__(self, name):
        if name.startswith('_'):
            raise AttributeError(name)
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name)


class Schema:
    """The private parameters of one node.

    node: the node's name in the launch files; config: the YAML file(s) its launch loads
    for it, relative to the package (for the docs); params: :class:`Param` s (or other
    Schemas' params, to share one declaration); doc: one line for the docs; sections:
    {key: doc} of the config file's keys that are not parameters but hold some of them
    (the navigation's ``profiles``).
    """

    def __init__(self, node, config, params, doc='', sections=None):
        self.node = node
        self.sections = dict(sections or {})
        self.config = (config,) if isinstance(config, str) else tuple(config)
        self.doc = doc
        self.params = {}
        for param in params:
            if param.name in self.params:
                raise ValueError("%s: parameter %s declared twice" % (node, param.name))
            self.params[param.name] = param

    def __getitem__(self, name):
        return self.params[name]

    def __iter__(self):
        return iter(self.params.values())

    @property
    def names(self):
        return list(self.params)

    def defaults(self):
        """{name: default} of every parameter."""
        return Values(((p.name, p.default) for p in self), self)

    def read(self, get_param, prefix='~'):
        """Every parameter read with ``get_param(prefix + name, default)`` and checked;
        returns :class:`Values`. Raises :class:`ParamError` at the first bad value."""
        return Values(((p.name, p.check(get_param(prefix + p.name, p.default), prefix))
                       for p in self), self)

    def markdown_rows(self):
        lines = ['| parameter | default | type | accepted | unit | meaning |',
                 '|---|---|---|---|---|---|']
        for p in self:
            where = '' if p.in_yaml else ' (not in the config file)'
            lines.append('| `%s` | `%s` | %s | %s | %s | %s%s |' % (
                p.name, _text(p.default), KIND_NAMES[p.kind], p.bounds(), p.unit,
                p.doc.replace('|', '\\|'), where))
        return lines

    def docstring(self, indent='    '):
        """The parameter list as a docstring section (reStructuredText bullets)."""
        out = ['', '%sPrivate parameters (declared in ``SCHEMA``; generated, with the '
               'values of %s):' % (indent, ', '.join(self.config)), '']
        for p in self:
            unit = ' [%s]' % p.unit if p.unit else ''
            bounds = p.bounds()
            out.append('%s- ``~%s``%s %s%s: %s' % (indent, p.name, unit, _text(p.default),
                                                  ' (%s)' % bounds if bounds else '',
                                                  p.doc))
        return '\n'.join(out) + '\n'

    def document(self, cls):
        """Class decorator: appends :meth:`docstring` to the class's docstring."""
        cls.__doc__ = (cls.__doc__ or '').rstrip() + '\n' + self.docstring()
        return cls


#: the node modules that declare a SCHEMA, in the order of the docs
NODE_MODULES = (
    'apf_explorer.sim.node',
    'apf_explorer.odometry.node',
    'apf_explorer.vision.node',
    'apf_explorer.mapping.node',
    'apf_explorer.navigation.node',
    'apf_explorer.supervisor',
    'apf_explorer.viz.paths',
    'apf_explorer.faults.node',
)


def schemas(modules=NODE_MODULES):
    """The SCHEMA of each node module (importing it: needs rospy on the path)."""
    import importlib
    found = []
    for name in modules:
        schema = getattr(importlib.import_module(name), 'SCHEMA', None)
        if schema is not None:
            found.append(schema)
    return found


def markdown(all_schemas=None):
    """docs/parameters.md: one table per node."""
    all_schemas = schemas() if all_schemas is None else all_schemas
    out = ['# Node parameters', '',
           'Generated by `python -m apf_explorer.paramschema --markdown` from each node\'s',
           '`SCHEMA` (`apf_explorer.paramschema`); do not edit by hand. The values the',
           'launch files use are in `config/` (a unit test holds them equal to these',
           'defaults, with the same units); a value outside "accepted" stops the node',
           'with one line naming it.', '']
    for schema in all_schemas:
        out.append('## `%s`' % schema.node)
        out.append('')
        if schema.doc:
            out.append(schema.doc)
            out.append('')
        out.append('Config: %s.' % ', '.join('`%s`' % c for c in schema.config))
        out.append('')
        out.extend(schema.markdown_rows())
        out.append('')
        for key, doc in schema.sections.items():
            out.append('`%s`: %s' % (key, doc))
            out.append('')
    return '\n'.join(out)


def main(argv=None):
    """Write (``--markdown``) or check (``--check``) docs/parameters.md."""
    import os
    from apf_explorer.docgen import write_or_check
    from apf_explorer.package import package_path
    return write_or_check('paramschema', os.path.join(package_path(), 'docs', 'parameters.md'),
                          markdown(), argv, main.__doc__)


if __name__ == '__main__':
    sys.exit(main())
