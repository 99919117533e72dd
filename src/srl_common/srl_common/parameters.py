"""Declared parameters with descriptors and ranges, from one spec table per node.

A node lists its parameters as ``ParameterSpec`` rows; ``declare_parameters`` declares each
with a descriptor (description, range, read-only), checks the values given at start-up and
refuses bad ones with a message that names the parameter, the rule and how to fix it. The
same checks guard later ``ros2 param set`` calls.

Parameters are honest at run time: a row that is not ``read_only`` takes effect when set (the
returned namespace is updated in place before the node's ``on_change`` hook runs, so code
that reads it at use time sees the new value, and the hook rebuilds what was derived from it);
a ``read_only`` row is refused by rclpy with a reason, and its descriptor says how to change
it (at start). A name given on the command line or in a parameter file that the node does not
declare is warned about once, on the node's first spin, with the names it knows (rclpy with
``allow_undeclared_parameters=False`` would ignore it silently).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter


class ParameterError(ValueError):
    """A parameter value the node refuses; the message says how to fix it."""


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter.

    ``minimum``/``maximum`` bound numbers (and every element of a numeric list); ``choices``
    lists the accepted strings; ``unit`` is appended to the description (SI units).
    ``type`` is needed only when ``default`` is an empty list.
    """

    name: str
    default: Any
    description: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False
    type: Parameter.Type | None = None

    def parameter_type(self) -> Parameter.Type:
        if self.type is not None:
            return self.type
        if isinstance(self.default, (list, tuple)) and not self.default:
            raise ValueError(f'parameter {self.name}: an empty-list default needs an explicit type')
        return Parameter.Type.from_parameter_value(
            list(self.default) if isinstance(self.default, tuple) else self.default)

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        if self.read_only:
            text += ' (read-only at run time: set it at start, --ros-args -p or a parameter file)'
        descriptor = ParameterDescriptor(
            name=self.name, type=self.parameter_type().value, description=text,
            read_only=self.read_only)
        constraints = []
        if self.choices:
            constraints.append('one of: ' + ', '.join(self.choices))
        # rclpy enforces ranges on scalars only; lists are checked by check_value.
        is_list = isinstance(self.default, (list, tuple))
        if self.minimum is not None or self.maximum is not None:
            low = -math.inf if self.minimum is None else self.minimum
            high = math.inf if self.maximum is None else self.maximum
            constraints.append(f'range [{low}, {high}]')
            if not is_list and isinstance(self.default, float):
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
            elif not is_list and isinstance(self.default, int) and not isinstance(self.default, bool):
                big = 2**63 - 1
                descriptor.integer_range = [IntegerRange(
                    from_value=int(max(low, -big)), to_value=int(min(high, big)), step=0)]
        descriptor.additional_constraints = '; '.join(constraints)
        return descriptor


def read_only_except(specs: Sequence[ParameterSpec], live: Collection[str] = ()) -> list[ParameterSpec]:
    """``specs`` with every row read-only but those named in ``live`` (what the node applies at
    run time): a node built once from its parameters declares them read-only, not writable
    and ignored."""
    return [spec if spec.name in live else dataclasses.replace(spec, read_only=True) for spec in specs]


def check_value(spec: ParameterSpec, value: Any) -> str | None:
    """Why ``value`` is not acceptable for ``spec``, or None when it is."""
    if spec.choices is not None and value not in spec.choices:
        return f'must be one of {list(spec.choices)}'
    numbers = value if isinstance(value, (list, tuple, Sequence)) and not isinstance(
        value, str) else [value]
    for number in numbers:
        if isinstance(number, bool) or not isinstance(number, (int, float)):
            continue
        if not math.isfinite(number):
            return 'must be finite'
        if spec.minimum is not None and number < spec.minimum:
            return f'must be >= {spec.minimum}'
        if spec.maximum is not None and number > spec.maximum:
            return f'must be <= {spec.maximum}'
    return None


def _refusal(node: Node, spec: ParameterSpec, value: Any, reason: str) -> str:
    return (f"{node.get_name()}: parameter '{spec.name}' = {value!r} {reason} "
            f'({spec.description}). Fix it in the parameter file or with '
            f'--ros-args -p {spec.name}:=<value>')


def _override(node: Node, name: str) -> Any:
    """The value given for ``name`` on the command line or in a parameter file."""
    # rclpy keeps overrides in a private dict; only used to word an error message.
    override = getattr(node, '_parameter_overrides', {}).get(name)
    return '?' if override is None else override.value


def declare_parameters(node: Node, specs: Sequence[ParameterSpec],
                       on_change: Callable[[set[str]], None] | None = None,
                       validate: Callable[[SimpleNamespace], None] | None = None) -> SimpleNamespace:
    """Declare ``specs`` on ``node``; return their values as attributes (``.`` read as ``_``).

    Raises ``ParameterError`` for a value outside its range or choices. Installs an on-set
    callback that rejects the same values when set at run time, and a post-set callback that
    writes accepted values into the returned namespace, then calls ``on_change`` with the
    changed attribute names (the node re-derives what depends on them). ``validate`` checks a
    run-time change as a whole (a copy of the namespace with the new values; ``ValueError``
    refuses the change with its message as the reason, e.g. lists that must agree in length)
    before anything is set. Read-only rows are refused by rclpy. A node calls
    ``warn_unknown_parameters`` once its last table is declared (``declare_autostart`` does).
    """
    by_name = {spec.name: spec for spec in specs}
    values = {}
    for spec in specs:
        try:
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            # rclpy types an empty list as a byte array: declare it by its type instead.
            declared = spec.parameter_type() if default == [] else default
            param = node.declare_parameter(spec.name, declared, spec.descriptor())
        except InvalidParameterValueException:
            raise ParameterError(_refusal(node, spec, _override(node, spec.name),
                                          'is outside ' + spec.descriptor().additional_constraints)
                                 ) from None
        except InvalidParameterTypeException:
            raise ParameterError(_refusal(
                node, spec, _override(node, spec.name),
                f'has the wrong type, expected {spec.parameter_type().name.lower()}')) from None
        value = param.value if param.value is not None else default
        reason = check_value(spec, value)
        if reason is not None:
            raise ParameterError(_refusal(node, spec, value, reason))
        values[spec.name.replace('.', '_')] = value
    namespace = SimpleNamespace(**values)

    def _on_set(params: list[Parameter]) -> SetParametersResult:
        for param in params:
            spec = by_name.get(param.name)
            if spec is None:
                continue
            reason = check_value(spec, param.value)
            if reason is not None:
                return SetParametersResult(
                    successful=False, reason=_refusal(node, spec, param.value, reason))
        if validate is not None:
            candidate = SimpleNamespace(**vars(namespace))
            for param in params:
                if param.name in by_name:
                    setattr(candidate, param.name.replace('.', '_'), param.value)
            try:
                validate(candidate)
            except ValueError as error:
                return SetParametersResult(successful=False, reason=f'{node.get_name()}: {error}')
        return SetParametersResult(successful=True)

    def _post_set(params: list[Parameter]) -> None:
        changed = set()
        for param in params:
            if param.name in by_name:
                attribute = param.name.replace('.', '_')
                setattr(namespace, attribute, param.value)
                changed.add(attribute)
        if changed and on_change is not None:
            on_change(changed)

    node.add_on_set_parameters_callback(_on_set)
    node.add_post_set_parameters_callback(_post_set)
    return namespace


#: Names rclpy itself reads from the overrides without declaring them as node parameters.
_RCLPY_PREFIXES = ('qos_overrides.',)


def unknown_parameters(node: Node) -> list[str]:
    """Names given to ``node`` (command line, parameter file, constructor overrides) that it
    has not declared, sorted."""
    overrides = getattr(node, '_parameter_overrides', {})  # rclpy's, filtered for this node
    return sorted(name for name in overrides
                  if not node.has_parameter(name) and not name.startswith(_RCLPY_PREFIXES))


def warn_unknown_parameters(node: Node) -> list[str]:
    """Log one warning naming ``node``'s unknown parameters and its known ones; return them
    (also kept as ``node.srl_unknown_parameters``). Call it after the node's last declaration:
    a name declared later would be reported too. No timer: an extra timer event would change
    when the EventsExecutor dispatches the node's own timers."""
    unknown = unknown_parameters(node)
    node.srl_unknown_parameters = unknown
    if unknown:
        known = sorted(name for name in node._parameters if not name.startswith(_RCLPY_PREFIXES))
        node.get_logger().warning(
            f'unknown parameter(s) {", ".join(unknown)} ignored (misspelt?); '
            f'{node.get_name()} knows: {", ".join(known)}')
    return unknown


#: Parameters of every node, not of its table: rclpy's clock and srl_common.lifecycle's start-up.
NODE_PARAMETERS = frozenset({'use_sim_time', 'autostart'})


def _type_matches(spec: ParameterSpec, value: Any) -> bool:
    expected = spec.parameter_type()
    try:
        given = Parameter.Type.from_parameter_value(list(value) if isinstance(value, tuple) else value)
        return given == expected
    except TypeError:
        return False


def _params_file_values(path: str, node_name: str) -> dict[str, Any]:
    """``ros__parameters`` for ``node_name`` in a ROS 2 parameter file, ``/**`` keys included.

    Parsed by rclpy's own reader, so a file the node accepts reads the same here; the
    node's own key overrides the wildcard, as for ``--ros-args --params-file``.
    """
    import yaml
    from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

    with open(path, encoding='utf-8') as stream:
        keys = set((yaml.safe_load(stream) or {}).keys())
    node_key = next((key for key in (node_name, '/' + node_name) if key in keys), None)
    if node_key is None and '/**' not in keys:
        return {}
    # One key at a time, then merged name by name: rclpy's reader merges the keys' nested groups
    # whole (a group under the node's key would drop the same group's /** entries), rcl per name.
    values: dict[str, Any] = {}
    for key in [k for k in ('/**', node_key) if k in keys]:
        messages = parameter_dict_from_yaml_file(path, use_wildcard=key == '/**', target_nodes=[key])
        values.update({name: parameter_value_to_python(msg.value) for name, msg in messages.items()})
    return values


def resolve_parameters(specs: Sequence[ParameterSpec], node_name: str, params_files: Sequence[str] = (),
                       overrides: dict[str, Any] | None = None, strict: bool = True) -> SimpleNamespace:
    """A node's parameter values without a node: what ``declare_parameters`` would give.

    Defaults from ``specs``, then each ROS 2 ``params_files`` entry for ``node_name`` (or
    ``/**``) in order, then ``overrides`` (``--set`` on the command line). Every value is
    checked as the node checks it; a name the node does not declare is refused with the list
    of known ones (``NODE_PARAMETERS``, which every node has, are accepted and ignored; with
    ``strict`` false, names outside ``specs`` are skipped, to read some parameters ahead of the
    rest). Raises ``ParameterError``.
    """
    by_name = {spec.name: spec for spec in specs}
    given: dict[str, tuple[Any, str]] = {}
    for path in params_files:
        for name, value in _params_file_values(str(path), node_name).items():
            given[name] = (value, f'parameter file {path}')
    for name, value in (overrides or {}).items():
        given[name] = (value, 'the command line')
    values = {spec.name: list(spec.default) if isinstance(spec.default, tuple) else spec.default
              for spec in specs}
    for name, (value, origin) in given.items():
        if name in NODE_PARAMETERS:
            continue
        spec = by_name.get(name)
        if spec is None and not strict:
            continue
        if spec is None:
            raise ParameterError(f"{node_name}: unknown parameter '{name}' (from {origin}); "
                                 f'known parameters: {", ".join(sorted(by_name))}')
        if isinstance(value, int) and not isinstance(value, bool) and isinstance(spec.default, float):
            value = float(value)  # 1 for 1.0, as a YAML or --set value is often written
        if isinstance(value, (list, tuple)) and value and isinstance(spec.default, (list, tuple)) and (
                spec.default and isinstance(spec.default[0], float)):
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
        if not (isinstance(value, (list, tuple)) and not value) and not _type_matches(spec, value):
            raise ParameterError(
                f"{node_name}: parameter '{name}' = {value!r} (from {origin}) has the wrong type, expected "
                f'{spec.parameter_type().name.lower()} ({spec.description})')
        reason = check_value(spec, value)
        if reason is not None:
            raise ParameterError(f"{node_name}: parameter '{name}' = {value!r} (from {origin}) {reason} "
                                 f'({spec.description})')
        values[name] = list(value) if isinstance(value, tuple) else value
    return SimpleNamespace(**{name.replace('.', '_'): value for name, value in values.items()})
