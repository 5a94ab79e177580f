"""Descriptor-declared, validated ROS parameters that build a core config object.

A node lists its parameters as `ParamSpec` rows and gives two functions: ``build(values)``
turns a complete ``{name: value}`` dict into the validated (frozen) config object of the core,
raising ValueError/TypeError with a reason for anything invalid; ``apply(config)`` swaps that
object into the node.  `ValidatedParameters` then

- declares every spec with a `ParameterDescriptor` (description with unit, FloatingPointRange /
  IntegerRange, choices in ``additional_constraints``, read-only for hardware limits);
- accepts an integer for a float parameter, from a params file (`--params-file`), the command
  line (``-p kp:=1``) or the SetParameters service (``ros2 param set node kp 1``): rclpy on its
  own refuses INTEGER for a DOUBLE parameter.  For the service a pre-set callback turns it
  into a float.  At declaration rclpy runs no pre-set callback and has no public accessor for
  the start-up overrides, so when the declaration fails on the type, the given value is read
  through a moment's declaration with dynamic typing (undeclared at once) and, if it is an
  integer, declared again as a float (all public API; it costs one extra declaration and
  parameter event, only for such a parameter);
- accepts, from the service, a string that reads as a finite number for a float parameter:
  ``ros2 param set`` and ``ros2 param load`` parse values as YAML 1.1, where ``2e-05`` (no
  dot, and what Python prints for a float below 1e-4) is a string, so the paper's K_I would
  otherwise be refused;
- validates a whole batch in the on-set callback by building the config from the current values
  with the batch applied: out of range, NaN/inf, wrong type, a bad choice or an inconsistent
  combination is refused with the reason, and nothing changes;
- applies the new config in the post-set callback, so a change takes effect at the next sample
  (the executor runs parameter services between sample callbacks).
"""
import math
import weakref
from collections.abc import Callable, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter

from dualpam_drivers.parameters import ParamSpec, checked_build

__all__ = ['ValidatedParameters', 'declare', 'descriptor']


def _number(text: str) -> float | None:
    """`text` as a finite float, or None if it is not one."""
    try:
        x = float(text)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


#: Each node's specs by name, over all its `ValidatedParameters` tables (its pre-set callback).
_TABLES: 'weakref.WeakKeyDictionary[Node, dict]' = weakref.WeakKeyDictionary()


def _as_declared(specs: dict, params: list) -> list:
    """`params` with an integer, or a string that reads as a finite number, given for a float
    parameter of `specs` turned into that float (the node's pre-set callback)."""
    out = []
    for p in params:
        spec = specs.get(p.name)
        if spec is not None and spec.kind is float:
            if p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif p.type_ == Parameter.Type.STRING and (x := _number(p.value)) is not None:
                p = Parameter(p.name, Parameter.Type.DOUBLE, x)
        out.append(p)
    return out


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The `ParameterDescriptor` that `spec` declares (description, range, choices, read-only)."""
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    lo, hi = spec.minimum, spec.maximum
    if spec.kind is float and (lo is not None or hi is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(-math.inf if lo is None else lo),
            to_value=float(math.inf if hi is None else hi), step=0.0)]
    elif spec.kind is int and (lo is not None or hi is not None):
        d.integer_range = [IntegerRange(
            from_value=int(-2 ** 63 if lo is None else lo),
            to_value=int(2 ** 63 - 1 if hi is None else hi), step=1)]
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return d


def declare(node: Node, spec: ParamSpec) -> Parameter:
    """Declare `spec` on `node` (descriptor from `descriptor`); returns the parameter.

    The start-up value (params file, ``-p``, ``parameter_overrides``) wins over the default as
    rclpy does; an integer given for a float parameter is declared as that float.

    Raises
    ------
    rclpy.exceptions.ParameterException
        For a value of the wrong type or outside the descriptor's range.
    """
    try:
        return node.declare_parameter(spec.name, spec.default, descriptor(spec))
    except InvalidParameterTypeException:
        if spec.kind is not float:
            raise
        given = _given_value(node, spec)
        if type(given) is not int:
            raise
    return node.declare_parameter(spec.name, float(given), descriptor(spec), ignore_override=True)


def _given_value(node, spec):
    """The start-up value of `spec`, whatever its type: declared for a moment with dynamic
    typing (no pre-set callback sees it; ours are added after the declarations)."""
    param = node.declare_parameter(spec.name, spec.default,
                                   ParameterDescriptor(dynamic_typing=True))
    node.undeclare_parameter(spec.name)
    return param.value


class ValidatedParameters:
    """The parameters of one node, declared from `specs`, validated by `build`, applied by `apply`.

    Parameters
    ----------
    node : rclpy.node.Node
    specs : sequence of ParamSpec
    build : callable
        ``build(values: dict) -> config``; raises ValueError/TypeError with a reason.
    apply : callable, optional
        ``apply(config)``; called once at construction and after every accepted change.
        Without it the node reads `config` when it needs it.

    Attributes
    ----------
    values : dict
        ``{name: value}`` of every spec, as accepted.
    config : object
        What `build` made of `values`.

    Raises
    ------
    ValueError
        At construction, if the start-up values (defaults and params file) do not build.
    """

    def __init__(self, node: Node, specs: Sequence[ParamSpec], build: Callable[[dict], object],
                 apply: Callable[[object], None] | None = None) -> None:
        self._node = node
        self._spec_list = tuple(specs)
        self._specs = {s.name: s for s in specs}
        self._build = build
        self._apply = apply
        self.values = {}
        for spec in specs:
            self.values[spec.name] = declare(node, spec).value
        try:
            self.config = checked_build(specs, build, self.values)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'{node.get_name()}: invalid parameters: {exc}') from exc
        if apply is not None:
            apply(self.config)
        tables = _TABLES.get(node)
        if tables is None:           # rclpy concatenates what each pre-set callback returns:
            tables = _TABLES[node] = {}      # one per node, for all of its tables
            node.add_pre_set_parameters_callback(lambda params: _as_declared(tables, params))
        tables.update(self._specs)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def _candidate(self, params):
        values = dict(self.values)
        for p in params:
            if p.name in self._specs:
                values[p.name] = p.value
        return values

    def _on_set(self, params):
        try:
            checked_build(self._spec_list, self._build, self._candidate(params))
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _post_set(self, params):
        if not any(p.name in self._specs for p in params):
            return
        self.values = self._candidate(params)
        self.config = self._build(dict(self.values))
        if self._apply is not None:
            self._apply(self.config)
