"""Parameters the pp way: descriptors with ranges, a config dataclass as parameters, and
updates validated first and applied only once accepted (shared/STYLE.md)."""

import dataclasses
import typing
from typing import (Any, Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Type,
                    TypeVar)

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

C = TypeVar('C')


def descriptor(description: str, read_only: bool = False,
               float_range: Optional[Tuple[float, float]] = None,
               int_range: Optional[Tuple[int, int]] = None) -> ParameterDescriptor:
    """A ParameterDescriptor with an optional closed range (float step 0, int step 1)."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if float_range is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(float_range[0]),
                                                     to_value=float(float_range[1]),
                                                     step=0.0)]
    if int_range is not None:
        d.integer_range = [IntegerRange(from_value=int(int_range[0]),
                                        to_value=int(int_range[1]), step=1)]
    return d


def string_array(node: Node, name: str) -> typing.List[str]:
    """A string-array parameter's value, [] when it was not set (a STRING_ARRAY declared
    without a default has none) or set to []."""
    empty = Parameter(name, Parameter.Type.STRING_ARRAY, [])
    return list(node.get_parameter_or(name, empty).value or [])


def _param_value(value):
    return list(value) if isinstance(value, tuple) else value


def _default_of(f: dataclasses.Field):
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


def field_descriptor(f: dataclasses.Field, text: str, read_only: bool = False,
                     bounds: Optional[Tuple[float, float]] = None) -> ParameterDescriptor:
    """The descriptor of the dataclass field `f` as a parameter: `text`, `read_only`, and
    the closed range `bounds` (low, high) when given: an IntegerRange for an int default,
    a FloatingPointRange for any other (a float, or a tuple of floats, whose elements
    then keep the bounds)."""
    if bounds is None:
        return descriptor(text, read_only=read_only)
    default = _default_of(f)
    if isinstance(default, int) and not isinstance(default, bool):
        return descriptor(text, read_only=read_only, int_range=bounds)
    return descriptor(text, read_only=read_only, float_range=bounds)


def declare_dataclass_parameters(node: Node, cls: Type[C], prefix: str,
                                 read_only: bool = False,
                                 ranges: Optional[Mapping[str, Tuple[float, float]]] = None,
                                 docs: Optional[Mapping[str, str]] = None) -> C:
    """Declare `<prefix><field>` for each field of the dataclass `cls` and return the
    configuration built from the values the node was started with (ValueError, naming the
    field, if the dataclass refuses them).

    Each parameter's default is the field's default; its description `docs[field]`, else
    the field's metadata `doc`, else its name and type; its range (low, high) `ranges[field]`,
    else the field's metadata `range`, else none (rclpy then refuses a value outside the
    range, at start and at run time). `read_only` for a node that builds its core once and
    cannot apply a change; a field's metadata `read_only` overrides it for that field.
    """
    hints = typing.get_type_hints(cls)
    ranges, docs = dict(ranges or {}), dict(docs or {})
    values = {}
    for f in dataclasses.fields(cls):
        text = docs.get(f.name) or f.metadata.get(
            'doc', f'{prefix.rstrip(".")} {f.name} ({hints[f.name]})')
        bounds = ranges.get(f.name, f.metadata.get('range'))
        desc = field_descriptor(f, text, f.metadata.get('read_only', read_only), bounds)
        node.declare_parameter(prefix + f.name, _param_value(_default_of(f)), desc)
        values[f.name] = node.get_parameter(prefix + f.name).value
    return dataclass_from_values(cls, values)


def dataclass_from_values(cls: Type[C], values: Dict[str, Any]) -> C:
    """`cls(**values)` with parameter lists made tuples; ValueError if the dataclass
    refuses them."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in values:
            v = values[f.name]
            kwargs[f.name] = tuple(v) if isinstance(v, (list, tuple)) or hasattr(
                v, 'tolist') else v
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ValueError(str(exc)) from exc


def updated_dataclass(config: C, params: Iterable[Parameter], prefix: str) -> C:
    """`config` with the `<prefix>*` parameters of `params` applied (ValueError if bad)."""
    values = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    for p in params:
        if p.name.startswith(prefix):
            values[p.name[len(prefix):]] = p.value
    return dataclass_from_values(type(config), values)


Validator = Callable[[Sequence[Parameter]], Any]
Applier = Callable[[Any], None]


class ValidatedParameters:
    """Validate a parameter update in the on-set callback, apply it in the post-set one.

    `validate(params)` raises ValueError (its message becomes the refusal's reason) or
    returns what `apply` needs (a new core, say), which the post-set callback hands to
    `apply(result)` once rclpy has accepted the whole update. Built once per node::

        ValidatedParameters(node, self._validate, self._apply)
    """

    def __init__(self, node: Node, validate: Validator, apply: Applier) -> None:
        self._validate = validate
        self._apply = apply
        self._pending: Dict[Tuple[Tuple[str, Any], ...], Any] = {}
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._on_post_set)

    @staticmethod
    def _key(params: Sequence[Parameter]):
        return tuple((p.name, repr(p.value)) for p in params)

    def _on_set(self, params: Sequence[Parameter]) -> SetParametersResult:
        try:
            result = self._validate(params)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = {self._key(params): result}
        return SetParametersResult(successful=True)

    def _on_post_set(self, params: Sequence[Parameter]) -> None:
        key = self._key(params)
        if key in self._pending:
            self._apply(self._pending.pop(key))
        self._pending.clear()
