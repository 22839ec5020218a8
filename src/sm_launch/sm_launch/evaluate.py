"""Evaluating a checked launch file: conditions, substitutions, and each ``node``'s command line.

:class:`Evaluation` visits the entities of a :class:`~.yaml_launch.LaunchFile` with the launch
arguments and collects one :class:`ProcessDescription` per ``node`` whose conditions hold, with the
command line ``launch_ros`` builds.
"""

import os
import shlex
from dataclasses import dataclass, field
from typing import Optional

import yaml

from . import jazzy_names
from .substitutions import Substitution

PARAM_TYPES = jazzy_names.PARAM_TYPES
OUTPUTS = jazzy_names.OUTPUTS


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


class Evaluation:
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
