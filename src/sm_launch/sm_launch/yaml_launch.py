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
"""

import os
import shlex
from dataclasses import dataclass, field
from typing import Optional

import yaml

from . import jazzy_names


class LaunchFileError(ValueError):
    """A launch file or a launch argument is wrong; the message is one line naming the file (and line)."""


# ----------------------------------------------------------------------------------------------
# Substitutions: the grammar of launch/frontend/grammar.lark, parsed by hand.
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Substitution:
    """``$(name arg ...)``; each argument is a tuple of parts (text or Substitution)."""

    name: str
    args: tuple


SUBSTITUTIONS = jazzy_names.SUBSTITUTIONS
_QUOTES = ('"', "'")


class _SubstitutionParser:
    def __init__(self, text):
        self.text = text
        self.pos = 0

    def fail(self, what):
        raise ValueError(f'{what} at character {self.pos + 1} of {self.text!r}')

    def peek(self, offset=0):
        i = self.pos + offset
        return self.text[i] if i < len(self.text) else ''

    def starts_substitution(self):
        return self.text.startswith('$(', self.pos)

    def template(self):
        """Top level: text (backslash escapes any character) and substitutions."""
        parts, buf = [], []
        while self.pos < len(self.text):
            if self.starts_substitution():
                if buf:
                    parts.append(''.join(buf))
                    buf = []
                parts.append(self.substitution(None))
            elif self.peek() == '\\' and self.peek(1):
                buf.append(self.peek(1))
                self.pos += 2
            else:
                buf.append(self.peek())
                self.pos += 1
        if buf:
            parts.append(''.join(buf))
        return tuple(parts)

    def substitution(self, quote):
        self.pos += 2
        start = self.pos
        if not self.peek().isalpha():
            self.fail('expected a substitution name after "$("')
        while self.peek() and (self.peek().isalnum() or self.peek() in '_-'):
            self.pos += 1
        name = self.text[start:self.pos]
        args = []
        while self.peek() == ' ':
            self.pos += 1
            args.append(self.argument(quote))
        if self.peek() != ')':
            self.fail(f'expected ")" closing $({name}' if self.peek() in ('', ' ') or self.peek().isalnum()
                      else f'unexpected {self.peek()!r} in $({name}')
        self.pos += 1
        if name not in SUBSTITUTIONS:
            raise ValueError(jazzy_names.refusal('substitution', name, SUBSTITUTIONS,
                                                 jazzy_names.JAZZY_ONLY_SUBSTITUTIONS))
        least, most = SUBSTITUTIONS[name].least, SUBSTITUTIONS[name].most
        if not least <= len(args) <= most:
            expected = f'{least}' if least == most else f'{least} to {most}'
            raise ValueError(f'$({name}) takes {expected} argument(s), got {len(args)}')
        return Substitution(name, tuple(args))

    def argument(self, quote):
        """One argument: a whole quoted template (only outside quotes) or unquoted parts."""
        if quote is None and self.peek() in _QUOTES:
            return self.quoted(self.peek())
        parts, buf = [], []
        while True:
            c = self.peek()
            if self.starts_substitution():
                if buf:
                    parts.append(''.join(buf))
                    buf = []
                parts.append(self.substitution(quote))
            elif c == '\\' and self.peek(1) not in ('', ' '):
                buf.append(self.peek(1))
                self.pos += 2
            elif c in ('', ' ', ')'):
                break
            elif c == '(' or c in _QUOTES and (quote is None or c == quote):
                self.fail(f'unexpected {c!r} in a substitution argument (quote the argument or escape it)')
            else:
                buf.append(c)
                self.pos += 1
        if buf:
            parts.append(''.join(buf))
        if not parts:
            self.fail('empty substitution argument')
        return tuple(parts)

    def quoted(self, quote):
        self.pos += 1
        parts, buf = [], []
        while True:
            c = self.peek()
            if not c:
                self.fail(f'unterminated {quote}')
            if c == quote:
                self.pos += 1
                break
            if self.starts_substitution():
                if buf:
                    parts.append(''.join(buf))
                    buf = []
                parts.append(self.substitution(quote))
            elif c == '\\' and self.peek(1):
                buf.append(self.peek(1))
                self.pos += 2
            else:
                buf.append(c)
                self.pos += 1
        if buf:
            parts.append(''.join(buf))
        if self.peek() not in ('', ' ', ')'):
            self.fail(f'unexpected {self.peek()!r} after a quoted argument')
        return tuple(parts)


def parse_substitutions(text):
    """``'a$(var b)c'`` -> ``('a', Substitution('var', (('b',),)), 'c')``; raises ValueError."""
    if text == '':
        return ('',)
    return _SubstitutionParser(text).template()


def has_substitution(parts):
    return any(isinstance(p, Substitution) for p in parts)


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


@dataclass
class ProcessDescription:
    """What to run for one ``node``: ``argv`` complete, ``env`` the variables to add to the environment."""

    name: str                       #: process label: exec_name, else the node name, else the executable
    argv: list
    env: dict = field(default_factory=dict)
    output: str = 'log'             #: screen | log | both
    shutdown_on_exit: bool = False  #: on_exit: shutdown
    node_name: Optional[str] = None  #: fully qualified when name and namespace are known
    package: Optional[str] = None
    executable: str = ''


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
        state = _Evaluation(self, environ if environ is not None else os.environ, params_dir,
                            package_share or _ament_share, package_prefix or _ament_prefix)
        state.visit(self.entities, dict(arguments))
        return state.processes


def _complete_prefix_path():
    """An activated venv has no AMENT_PREFIX_PATH: add the interpreter's prefix (children inherit it)."""
    from sm_bag.ament import complete_prefix_path
    complete_prefix_path()


def _ament_share(package):
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    _complete_prefix_path()
    try:
        return get_package_share_directory(package)
    except PackageNotFoundError:
        raise LookupError(f"package '{package}' not found (AMENT_PREFIX_PATH="
                          f"{os.environ.get('AMENT_PREFIX_PATH', '')!r})") from None


def _ament_prefix(package):
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    _complete_prefix_path()
    try:
        return get_package_prefix(package)
    except PackageNotFoundError:
        raise LookupError(f"package '{package}' not found (AMENT_PREFIX_PATH="
                          f"{os.environ.get('AMENT_PREFIX_PATH', '')!r})") from None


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

def _yaml_value(text):
    """launch's coerce_to_type(value, None): YAML rules on a substituted string ('' stays '')."""
    if not text:
        return text
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        raise ValueError(f'cannot read {text!r} as a YAML value') from None
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list) and all(isinstance(v, (bool, int, float, str)) for v in value) \
            and len({type(v) for v in value}) <= 1:
        return value
    raise ValueError(f'{text!r} is not a scalar or a list of one type')


def _typed_value(text, type_name):
    if type_name in (None, 'yaml'):
        return _yaml_value(text)
    kind = PARAM_TYPES[type_name]
    if kind is str:
        return text
    if isinstance(kind, tuple):
        value = yaml.safe_load(text) if text else None
        if not isinstance(value, list) or not all(isinstance(v, kind[1]) for v in value):
            raise ValueError(f'{text!r} is not a {type_name}')
        return value
    if kind in (int, float):
        return kind(text)
    value = yaml.safe_load({'1': 'true', '0': 'false'}.get(text, text))
    if not isinstance(value, bool):
        raise ValueError(f'{text!r} is not a bool')
    return value


def _is_true(text, what):
    value = text.strip().lower()
    if value in ('true', '1'):
        return True
    if value in ('false', '0'):
        return False
    raise ValueError(f"{what} must be true/false/1/0, got {text!r}")


class _Evaluation:
    def __init__(self, lf, environ, params_dir, package_share, package_prefix):
        self.lf, self.environ, self.params_dir = lf, environ, params_dir
        self.package_share, self.package_prefix = package_share, package_prefix
        self.processes = []
        self.line = 0

    def fail(self, what):
        return self.lf.error(self.line, what)

    def sub(self, parts, configs):
        """Perform the substitutions of ``parts`` -> str."""
        out = []
        for part in parts:
            if isinstance(part, str):
                out.append(part)
                continue
            args = part.args
            if part.name == 'var':
                name = self.sub(args[0], configs)
                if name in configs:
                    out.append(configs[name])
                elif len(args) == 2:
                    out.append(self.sub(args[1], configs))
                else:
                    raise self.fail(f"$(var {name}): launch argument '{name}' is not set")
            elif part.name == 'env':
                name = self.sub(args[0], configs)
                value = self.environ.get(name)
                if value is None and len(args) == 2:
                    value = self.sub(args[1], configs)
                if value is None:
                    raise self.fail(f"$(env {name}): environment variable '{name}' is not set")
                out.append(value)
            elif part.name == 'find-pkg-share':
                try:
                    out.append(self.package_share(self.sub(args[0], configs)))
                except LookupError as exc:
                    raise self.fail(f'$(find-pkg-share): {exc.args[0]}') from None
            elif part.name == 'dirname':
                out.append(os.path.dirname(self.lf.path))
            elif part.name == 'equals':
                out.append(str(_equals(self.sub(args[0], configs), self.sub(args[1], configs))).lower())
            elif part.name == 'if':  # launch's IfElseSubstitution
                condition = self.sub(args[0], configs)
                try:
                    truth = _typed_value(condition, 'bool')
                except ValueError:
                    raise self.fail(f'$(if): condition {condition!r} is not a bool') from None
                chosen = args[1] if truth else (args[2] if len(args) == 3 else ('',))
                out.append(self.sub(chosen, configs))
        return ''.join(out)

    def condition_holds(self, entity, configs):
        for key, wanted in (('if', True), ('unless', False)):
            if key in entity.attrs:
                try:
                    return _is_true(self.sub(entity.attrs[key], configs), f"'{key}'") == wanted
                except ValueError as exc:
                    raise self.fail(f'{entity.tag}: {exc}') from None
        return True

    def visit(self, entities, configs):
        for entity in entities:
            self.line = entity.line
            if not self.condition_holds(entity, configs):
                continue
            getattr(self, 'visit_' + entity.tag)(entity, configs)

    def visit_arg(self, e, configs):
        name = e.attrs['name']
        if name not in configs:
            if 'default' not in e.attrs:
                raise self.fail(f"launch argument '{name}' is required (pass {name}:=VALUE)")
            configs[name] = self.sub(e.attrs['default'], configs)
        choices = e.attrs.get('choice')
        if choices is not None and configs[name] not in choices:
            raise self.fail(f"launch argument '{name}': {configs[name]!r} is not one of {choices}")

    def visit_let(self, e, configs):
        configs[self.sub(e.attrs['name'], configs)] = self.sub(e.attrs['value'], configs)

    def visit_group(self, e, configs):
        scoped, forwarding = e.attrs.get('scoped', True), e.attrs.get('forwarding', True)
        keep = {self.sub(k['name'], configs): self.sub(k['value'], configs) for k in e.attrs.get('keep', [])}
        if not scoped:
            configs.update(keep)
            self.visit(e.children, configs)
            return
        inner = dict(configs) if forwarding else {}
        inner.update(keep)
        self.visit(e.children, inner)

    def visit_node(self, e, configs):
        a = e.attrs
        s = lambda key: self.sub(a[key], configs) if key in a else None  # noqa: E731
        package, executable = s('pkg'), s('exec')
        if package is not None:
            try:
                prefix = self.package_prefix(package)
            except LookupError as exc:
                raise self.fail(f'node: {exc.args[0]}') from None
            libexec = os.path.join(prefix, 'lib', package)
            path = os.path.join(libexec, executable)
            if not (os.path.isfile(path) and os.access(path, os.X_OK)):
                raise self.fail(f"node: executable '{executable}' not found in {libexec}")
            command = [path]
        else:
            command = [executable]
        if 'args' in a:
            command += self.cmdline(a['args'], configs)
        if 'ros_args' in a:
            command += ['--ros-args'] + self.cmdline(a['ros_args'], configs)
        command.append('--ros-args')
        node, namespace = s('name'), s('namespace')
        if node is not None:
            node = node.lstrip('/')
            command += ['-r', f'__node:={node}']
        if namespace is not None:
            namespace = namespace.rstrip('/') if namespace.strip('/') else ''
            namespace = '/' + namespace.lstrip('/')
            command += ['-r', f'__ns:={namespace}']
        node_name = None
        if node is not None and namespace is not None:
            node_name = namespace.rstrip('/') + '/' + node
        label = s('exec_name') or node or os.path.basename(executable)
        label = self.unique(label)
        command += self.parameters(a.get('param', []), configs, node_name, label)
        for remap in a.get('remap', []):
            command += ['-r', f"{self.sub(remap['from'], configs)}:={self.sub(remap['to'], configs)}"]
        output = s('output') or 'log'
        if output not in OUTPUTS:
            raise self.fail(f"node: output must be one of {', '.join(OUTPUTS)}, got {output!r}")
        prefix_text = s('launch-prefix')
        prefix = shlex.split(prefix_text) if prefix_text else []
        env = {self.sub(v['name'], configs): self.sub(v['value'], configs) for v in a.get('env', [])}
        self.processes.append(ProcessDescription(
            name=label, argv=prefix + command, env=env, output=output, shutdown_on_exit='on_exit' in a,
            node_name=node_name, package=package, executable=executable))

    def unique(self, label):
        taken = {p.name for p in self.processes}
        if label not in taken:
            return label
        k = 2
        while f'{label}-{k}' in taken:
            k += 1
        return f'{label}-{k}'

    def cmdline(self, parts, configs):
        """launch's ExecuteProcess._parse_cmdline: text splits on spaces (shlex), a substitution stays one word."""
        words, current = [], []
        for part in parts:
            if isinstance(part, Substitution):
                current.append(self.sub((part,), configs))
                continue
            tokens = shlex.split(part)
            if not tokens:
                if current:
                    words.append(''.join(current))
                current = []
                continue
            if part[0].isspace() and current:
                words.append(''.join(current))
                current = []
            current.append(tokens[0])
            if len(tokens) > 1:
                words.append(''.join(current))
                words.extend(tokens[1:-1])
                current = [tokens[-1]]
            if part[-1].isspace():
                words.append(''.join(current))
                current = []
        if current:
            words.append(''.join(current))
        return words

    def parameters(self, params, configs, node_name, label):
        """``--params-file`` arguments: files as given, runs of name/value entries written to one file each."""
        out, pending = [], {}

        def flush():
            if not pending:
                return
            os.makedirs(self.params_dir, exist_ok=True)
            path = os.path.join(self.params_dir, f'{label}_params_{len(out) // 2}.yaml')
            with open(path, 'w', encoding='utf-8') as f:
                yaml.safe_dump({node_name or '/**': {'ros__parameters': dict(pending)}}, f, default_flow_style=False)
            out.extend(['--params-file', path])
            pending.clear()

        for param in params:
            if 'from' in param:
                flush()
                path = os.path.abspath(self.sub(param['from'], configs))
                if not os.path.isfile(path):
                    raise self.fail(f'param from: {path} is not a file')
                out.extend(['--params-file', path])
            else:
                pending.update(self.named_parameter(param, configs, ''))
        flush()
        return out

    def named_parameter(self, param, configs, prefix):
        name = prefix + self.sub(param['name'], configs)
        if 'param' in param:
            values = {}
            for child in param['param']:
                values.update(self.named_parameter(child, configs, name + '.'))
            return values
        value, type_name = param['value'], param['type']
        try:
            if isinstance(value, list):
                items = [_typed_value(self.sub(v, configs), None if type_name is None else _item_type(type_name))
                         if isinstance(v, tuple) else v for v in value]
                if len({type(v) for v in items}) > 1:
                    raise ValueError('the list items are not of one type')
                return {name: items}
            if isinstance(value, tuple):
                return {name: _typed_value(self.sub(value, configs), type_name)}
            return {name: value}
        except ValueError as exc:
            raise self.fail(f"param '{name}': {exc}") from None


def _item_type(type_name):
    return type_name[len('list_of_'):] if type_name.startswith('list_of_') else type_name


def _equals(left, right):
    """launch's EqualsSubstitution: booleans by truth, numbers by isclose, else the strings."""
    import math
    bools = ('true', 'false', '1', '0')
    if left.lower() in bools and right.lower() in bools:
        return (left.lower() in ('true', '1')) == (right.lower() in ('true', '1'))
    try:
        return math.isclose(float(left), float(right))
    except ValueError:
        return left == right


def parse_launch_arguments(items):
    """``['a:=1', 'b:=x']`` -> ``{'a': '1', 'b': 'x'}``; raises LaunchFileError for a word without ``:=``."""
    out = {}
    for item in items:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            raise LaunchFileError(f"launch argument {item!r}: expected NAME:=VALUE")
        out[name] = value
    return out


def find_launch_file(package, file_name, package_share=None):
    """``share/<package>/launch/<file_name>``, else the first ``share/<package>/**/<file_name>`` (as ros2 launch)."""
    try:
        share = (package_share or _ament_share)(package)
    except LookupError as exc:
        raise LaunchFileError(exc.args[0]) from None
    direct = os.path.join(share, 'launch', file_name)
    if os.path.isfile(direct):
        return direct
    for root, _dirs, files in sorted(os.walk(share, followlinks=True)):
        if file_name in files:
            return os.path.join(root, file_name)
    raise LaunchFileError(f"file '{file_name}' not found in package '{package}' ({share})")
