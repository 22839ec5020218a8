"""ROS 2 YAML launch files (the ``launch_yaml`` frontend's format, Jazzy) read and evaluated without ``launch``.

Pure: PyYAML and ``ament_index_python`` only, no rclpy, no processes. :func:`load` reads a
``*.launch.yaml`` file and checks every tag, attribute and substitution up front (as ``ros2 launch``
parses the whole file before running it); :meth:`LaunchFile.evaluate` visits it with the given
launch arguments and returns one :class:`ProcessDescription` per ``node`` that its ``if``/``unless``
conditions let through, with the command line ``launch_ros`` builds::

    [launch-prefix...] <prefix of pkg>/lib/<pkg>/<exec> [args...] [--ros-args ros_args...]
        --ros-args [-r __node:=NAME] [-r __ns:=/NS] [--params-file FILE | ...] [-r FROM:=TO ...]

The subset: ``launch``; ``arg`` (name, default, description, choice); ``let`` (name, value);
``group`` (scoped, forwarding, keep, children); ``node`` (pkg, exec, exec_name, name, namespace,
param (name/value, nested, type; ``from:`` a params file), remap, args, ros_args, env, output,
launch-prefix, on_exit: shutdown); ``if``/``unless`` on each; the substitutions ``$(var NAME
[DEFAULT])``, ``$(env NAME [DEFAULT])``, ``$(find-pkg-share PKG)``, ``$(dirname)``, ``$(equals A B)``
and ``$(if COND A [B])``. Every name is Jazzy's, listed with its source file in :mod:`.jazzy_names`;
anything else is a :class:`LaunchFileError` with the file, the line and the name.

This module reads and checks; :mod:`.substitutions` parses ``$(...)``, :mod:`.evaluate` evaluates,
:mod:`.ament_lookup` finds packages.
"""

import os
from dataclasses import dataclass
from typing import Optional

import yaml

from . import jazzy_names
from .ament_lookup import ament_prefix, ament_share, find_launch_file  # noqa: F401 (re-exported)
from .evaluate import Evaluation, ProcessDescription  # noqa: F401 (re-exported)
from .errors import LaunchFileError
from .substitutions import SUBSTITUTIONS, Substitution, has_substitution, parse_substitutions  # noqa: F401

# ----------------------------------------------------------------------------------------------
# The file: YAML with line numbers, every entity checked against its schema.
# ----------------------------------------------------------------------------------------------

class _Map(dict):
    line = 0
    key_lines = {}  #: key -> its line: errors point at the attribute, not at its entity's first line


class _LineLoader(yaml.SafeLoader):
    pass


def _construct_map(loader, node):
    loader.flatten_mapping(node)
    mapping = _Map(loader.construct_pairs(node, deep=True))
    mapping.line = node.start_mark.line + 1
    mapping.key_lines = {key.value: key.start_mark.line + 1 for key, _value in node.value
                         if isinstance(key, yaml.ScalarNode)}
    return mapping


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_map)

_CONDITION = ('if', 'unless')
#: tag -> its names (jazzy_names.Tag: attributes, required ones, Jazzy's others)
SCHEMA = jazzy_names.TAGS
#: Attributes that hold a list of sub-entities, and the names of those.
LISTS = jazzy_names.SUB_ENTITIES
PARAM_TYPES = jazzy_names.PARAM_TYPES
OUTPUTS = jazzy_names.OUTPUTS


@dataclass
class DeclaredArgument:
    """An ``arg`` of the file (wherever it is, also inside conditional groups)."""

    name: str
    default: Optional[str]
    description: str
    choices: Optional[list]


class _Entity:
    """A checked tag: its type, attributes (raw YAML values, substitutions parsed) and line."""

    def __init__(self, tag, attrs, line, children=()):
        self.tag, self.attrs, self.line, self.children = tag, attrs, line, list(children)


class LaunchFile:
    """A loaded, checked launch file; :meth:`evaluate` turns it into process descriptions."""

    def __init__(self, path, entities):
        self.path = os.path.abspath(path)
        self.entities = entities

    # -- errors --------------------------------------------------------------------------------
    def error(self, line, what):
        where = f'{self.path}:{line}' if line else self.path
        return LaunchFileError(f'{where}: {what}')

    # -- static view ---------------------------------------------------------------------------
    def declared_arguments(self):
        """Every ``arg`` of the file in order (conditional ones included), for ``--show-args``."""
        found = []

        def walk(entities):
            for e in entities:
                if e.tag == 'arg':
                    if not any(a.name == e.attrs['name'] for a in found):
                        found.append(DeclaredArgument(e.attrs['name'], e.attrs.get('default_text'),
                                                      e.attrs.get('description', ''), e.attrs.get('choice')))
                walk(e.children)
        walk(self.entities)
        return found

    # -- evaluation ----------------------------------------------------------------------------
    def evaluate(self, arguments=None, environ=None, params_dir=None, package_share=None, package_prefix=None):
        """The processes this file starts with ``arguments`` (``{name: value}``, as ``name:=value``).

        :param environ: environment for ``$(env)`` (default ``os.environ``)
        :param params_dir: where name/value parameters are written as params files (default: a new
            temporary directory)
        :param package_share: ``pkg -> share directory`` (default ``ament_index_python``'s)
        :param package_prefix: ``pkg -> install prefix`` (default ``ament_index_python``'s)
        :raises LaunchFileError: an undeclared or missing argument, a bad value, an unknown package
            or executable
        """
        arguments = dict(arguments or {})
        declared = {a.name for a in self.declared_arguments()}
        unknown = sorted(set(arguments) - declared)
        if unknown:
            raise self.error(0, f"argument '{unknown[0]}' is not declared by this file "
                                f"(declared: {', '.join(sorted(declared)) or 'none'})")
        if params_dir is None:
            import tempfile
            params_dir = tempfile.mkdtemp(prefix='sm_launch_params_')
        state = Evaluation(self, environ if environ is not None else os.environ, params_dir,
                            package_share or ament_share, package_prefix or ament_prefix)
        state.visit(self.entities, dict(arguments))
        return state.processes


def load(path):
    """Read and check ``path``; raises :class:`LaunchFileError` (also for YAML syntax errors)."""
    try:
        with open(path, encoding='utf-8') as f:
            tree = yaml.load(f, Loader=_LineLoader)  # noqa: S506 - a SafeLoader subclass
    except OSError as exc:
        raise LaunchFileError(f'{path}: cannot read: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f'{path}:{mark.line + 1}' if mark else path
        raise LaunchFileError(f'{where}: not YAML: {getattr(exc, "problem", exc)}') from None
    checker = LaunchFile(path, [])
    if not isinstance(tree, dict) or list(tree) != ['launch']:
        raise checker.error(0, "expected one root key 'launch'")
    root = tree['launch']
    if isinstance(root, dict):
        _check_keys(checker, root.line, 'launch', root, jazzy_names.ROOT)
        root = root.get('children', [])
    checker.entities = _check_children(checker, root, getattr(tree, 'line', 1), 'launch')
    return checker


def _check_children(lf, items, line, parent):
    if items is None:
        return []
    if not isinstance(items, list):
        raise lf.error(line, f'{parent}: expected a list of entities')
    entities = []
    for item in items:
        if not isinstance(item, dict) or len(item) != 1:
            raise lf.error(getattr(item, 'line', line), f'{parent}: each entity is a mapping with one key, '
                                                       'its tag (e.g. "- node: {...}")')
        tag, body = next(iter(item.items()))
        entities.append(_check_entity(lf, tag, body, getattr(item, 'line', line)))
    return entities


def _string(lf, line, tag, key, value):
    """launch_yaml reads these attributes as strings without coercion: `default: true` is a TypeError there."""
    if not isinstance(value, str):
        raise lf.error(line, f"{tag}: attribute '{key}' must be a string (quote it: '{value}')")
    try:
        return parse_substitutions(value)
    except ValueError as exc:
        raise lf.error(line, f"{tag}: attribute '{key}': {exc}") from None


def _sub_list(lf, line, tag, key, value):
    if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
        raise lf.error(line, f"{tag}: attribute '{key}' must be a list of mappings")
    out = []
    for entry in value:
        _check_keys(lf, getattr(entry, 'line', line), f'{tag} {key}', entry, LISTS[key])
        out.append({k: (v if key == 'choice' else _string(lf, _line_of(entry, k, line), f'{tag} {key}', k, v))
                    for k, v in entry.items()})
    return out


def _line_of(body, key, line):
    """The line of ``body``'s ``key`` (``line`` for a mapping read without lines)."""
    return body.key_lines.get(key, body.line) if isinstance(body, _Map) else line


def _check_keys(lf, line, tag, body, names):
    """Every key of ``body`` one of ``names`` (a jazzy_names.Tag), its required ones present."""
    for key in body:
        if key not in names.attributes:
            raise lf.error(_line_of(body, key, line),
                           f'{tag}: ' + jazzy_names.refusal('attribute', key, names.attributes, names.jazzy_only))
    for key in sorted(names.required):
        if key not in body:
            raise lf.error(line, f"{tag}: missing attribute '{key}'")


def _check_entity(lf, tag, body, line):
    if tag not in SCHEMA:
        raise lf.error(line, jazzy_names.refusal('tag', tag, SCHEMA, jazzy_names.JAZZY_ONLY_TAGS))
    if tag == 'group' and isinstance(body, list):
        body = {'children': body}
    if not isinstance(body, dict):
        raise lf.error(line, f'{tag}: expected a mapping of attributes')
    line = getattr(body, 'line', line)
    _check_keys(lf, line, tag, body, SCHEMA[tag])
    if 'if' in body and 'unless' in body:
        raise lf.error(line, f"{tag}: 'if' and 'unless' cannot be used together")
    attrs, children = {}, []
    for key, value in body.items():
        kline = _line_of(body, key, line)
        if key in _CONDITION or key in ('name', 'value', 'default', 'exec', 'pkg', 'exec_name', 'namespace',
                                        'args', 'ros_args', 'output', 'launch-prefix'):
            attrs[key] = _string(lf, kline, tag, key, value)
        elif key == 'description':
            attrs[key] = _unescape(_plain(lf, kline, tag, key, value))
        elif key in ('scoped', 'forwarding'):
            if not isinstance(value, bool):
                raise lf.error(kline, f"{tag}: attribute '{key}' must be true or false")
            attrs[key] = value
        elif key == 'on_exit':
            if value not in jazzy_names.ON_EXIT:
                raise lf.error(kline, f"{tag}: on_exit must be 'shutdown' (the only action launch has), got {value!r}")
            attrs[key] = value
        elif key in LISTS:
            attrs[key] = _sub_list(lf, kline, tag, key, value)
        elif key == 'param':
            attrs[key] = _check_params(lf, kline, value, top=True)
        elif key == 'children':
            children = _check_children(lf, value, kline, tag)
    if tag == 'arg':
        name = attrs['name']
        if has_substitution(name):
            raise lf.error(line, "arg: 'name' cannot hold substitutions")
        attrs['name'] = ''.join(name)
        if 'default' in attrs:
            attrs['default_text'] = body['default']
        if 'choice' in attrs:
            choices = []
            for c in attrs['choice']:
                if not isinstance(c['value'], str):
                    raise lf.error(line, "arg: choice 'value' must be a string")
                choices.append(_unescape(c['value']))
            attrs['choice'] = choices
            default = attrs.get('default')
            if default is not None and not has_substitution(default) and ''.join(default) not in choices:
                raise lf.error(line, f"arg '{attrs['name']}': default {''.join(default)!r} is not one of {choices}")
    return _Entity(tag, attrs, line, children)


def _plain(lf, line, tag, key, value):
    if not isinstance(value, str):
        raise lf.error(line, f"{tag}: attribute '{key}' must be a string")
    return value


def _unescape(text):
    out, i = [], 0
    while i < len(text):
        if text[i] == '\\' and i + 1 < len(text):
            out.append(text[i + 1])
            i += 2
        else:
            out.append(text[i])
            i += 1
    return ''.join(out)


def _check_params(lf, line, value, top):
    if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
        raise lf.error(line, "node: attribute 'param' must be a list of mappings")
    params = []
    for entry in value:
        eline = getattr(entry, 'line', line)
        if top and 'from' in entry:
            _check_keys(lf, eline, 'param', entry, jazzy_names.PARAM_FILE)
            params.append({'from': _string(lf, _line_of(entry, 'from', eline), 'param', 'from', entry['from'])})
            continue
        _check_keys(lf, eline, 'param', entry, jazzy_names.PARAM_VALUE)
        param = {'name': _string(lf, _line_of(entry, 'name', eline), 'param', 'name', entry['name']), 'line': eline}
        if 'param' in entry:
            if 'value' in entry or 'type' in entry:
                raise lf.error(eline, "param: nested 'param' excludes 'value' and 'type'")
            param['param'] = _check_params(lf, eline, entry['param'], top=False)
        elif 'value' not in entry:
            raise lf.error(eline, "param: needs 'value', nested 'param' or (at the top) 'from'")
        else:
            if 'type' in entry and entry['type'] not in PARAM_TYPES:
                raise lf.error(eline, f"param: unknown type {entry['type']!r} (one of {', '.join(PARAM_TYPES)})")
            param['type'] = entry.get('type')
            param['value'] = _check_param_value(lf, _line_of(entry, 'value', eline), entry['value'])
        params.append(param)
    return params


def _check_param_value(lf, line, value):
    """Scalars or a list of one type (launch's parse_if_substitutions); strings get their substitutions parsed."""
    def one(v):
        if isinstance(v, str):
            try:
                parts = parse_substitutions(v)
            except ValueError as exc:
                raise lf.error(line, f'param value: {exc}') from None
            return parts if has_substitution(parts) else ''.join(parts)
        if isinstance(v, (bool, int, float)):
            return v
        raise lf.error(line, f'param value: expected a string, number, bool or a list of them, got {type(v).__name__}')
    if isinstance(value, list):
        items = [one(v) for v in value]
        kinds = {type(v) for v in items if not isinstance(v, tuple)}
        if len(kinds) > 1:
            raise lf.error(line, 'param value: list items must all have one type (e.g. write 1.0, not 1, '
                                 'beside floats)')
        return items
    return one(value)


# ----------------------------------------------------------------------------------------------
# Evaluation
# ----------------------------------------------------------------------------------------------


def parse_launch_arguments(items):
    """``['a:=1', 'b:=x']`` -> ``{'a': '1', 'b': 'x'}``; raises LaunchFileError for a word without ``:=``."""
    out = {}
    for item in items:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            raise LaunchFileError(f"launch argument {item!r}: expected NAME:=VALUE")
        out[name] = value
    return out
