"""Node parameters declared from a schema in generate_parameter_library's YAML format.

generate_parameter_library (GPL) is not on PyPI, so this small loader reads its schema format
and declares each parameter with a descriptor: its type, its description (with the validation
in words), ``read_only`` and, for numbers with bounds, the range that ``ros2 param describe``
shows and rclpy enforces. The values (defaults, ``-p`` overrides, ``--params-file``) are
validated at start; the first invalid one raises :class:`ParameterError` naming it, so the node
exits with that message before it starts anything. A schema looks like::

    contact_aware_controller:          # the node's name
      force_limit:
        type: double                   # bool, int, double, string, and <type>_array
        default_value: 15.0
        description: "f_max (N): the bound on every contact force"
        read_only: true                # the node reads it once, at start
        validation:
          gt<>: [0.0]

Validators (GPL's names): ``gt<>``, ``gt_eq<>``, ``lt<>``, ``lt_eq<>``, ``bounds<>`` [lo, hi]
(inclusive), ``one_of<>`` [[values]], ``fixed_size<>`` [n], ``size_lt<>`` [n], ``size_gt<>``
[n], ``not_empty<>`` [], ``element_bounds<>`` [lo, hi]. An array whose ``default_value`` is
``[]`` is declared by type only: empty unless given. Every number must be finite (NaN and inf
are rejected), which GPL leaves to the validators.

ROS-free but for :func:`declare`, which needs an rclpy node.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import yaml

from .config import ConfigError

TYPES = {"bool": bool, "int": int, "double": float, "string": str,
         "bool_array": bool, "int_array": int, "double_array": float, "string_array": str}
VALIDATORS = ("gt<>", "gt_eq<>", "lt<>", "lt_eq<>", "bounds<>", "one_of<>", "fixed_size<>", "size_lt<>",
              "size_gt<>", "not_empty<>", "element_bounds<>")


class ParameterError(ConfigError):
    """A parameter value or a schema is invalid; the message names it."""


@dataclass
class ParameterSpec:
    name: str
    type: str
    default: object
    description: str = ""
    read_only: bool = True
    validation: dict = field(default_factory=dict)

    @property
    def is_array(self) -> bool:
        return self.type.endswith("_array")

    def explain(self) -> str:
        """The validation in words, for the descriptor."""
        words = {"gt<>": "> {0}", "gt_eq<>": ">= {0}", "lt<>": "< {0}", "lt_eq<>": "<= {0}",
                 "bounds<>": "in [{0}, {1}]", "one_of<>": "one of {0}", "fixed_size<>": "exactly {0} entries",
                 "size_lt<>": "fewer than {0} entries", "size_gt<>": "more than {0} entries",
                 "not_empty<>": "not empty", "element_bounds<>": "each entry in [{0}, {1}]"}
        return ", ".join(words[k].format(*args) for k, args in self.validation.items())


def _element_ok(spec: ParameterSpec, v) -> bool:
    t = TYPES[spec.type]
    if t is float:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if t is int:
        return isinstance(v, int) and not isinstance(v, bool)
    return isinstance(v, t)


def check(spec: ParameterSpec, value) -> str:
    """'' when ``value`` is valid for ``spec``, else what is wrong with it."""
    if spec.is_array:
        if not isinstance(value, (list, tuple)) or not all(_element_ok(spec, v) for v in value):
            return f"must be a list of {spec.type[:-6]} values" + (" (finite)" if TYPES[spec.type] is float else "") + \
                f", got {value!r}"
    elif not _element_ok(spec, value):
        return f"must be a{'n' if spec.type == 'int' else ''} {spec.type}" + \
            (" (finite)" if TYPES[spec.type] is float else "") + f", got {value!r}"
    for name, args in spec.validation.items():
        ok = {
            "gt<>": lambda: value > args[0], "gt_eq<>": lambda: value >= args[0],
            "lt<>": lambda: value < args[0], "lt_eq<>": lambda: value <= args[0],
            "bounds<>": lambda: args[0] <= value <= args[1], "one_of<>": lambda: value in args[0],
            "fixed_size<>": lambda: len(value) == args[0], "size_lt<>": lambda: len(value) < args[0],
            "size_gt<>": lambda: len(value) > args[0], "not_empty<>": lambda: len(value) > 0,
            "element_bounds<>": lambda: all(args[0] <= v <= args[1] for v in value),
        }[name]()
        if not ok:
            return f"must be {spec.explain()}, got {value!r}"
    return ""


def load_schema(path) -> tuple[str, dict[str, ParameterSpec]]:
    """(node name, {parameter: spec}) of a schema file; a malformed schema raises ParameterError."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ParameterError(f"{path}: cannot read the parameter schema: {e}") from None
    if not isinstance(doc, dict) or len(doc) != 1:
        raise ParameterError(f"{path}: a schema has one top-level key, the node's name")
    (node, params), = doc.items()
    if not isinstance(params, dict):
        raise ParameterError(f"{path}: '{node}' must map parameter names to their definitions")
    specs = {}
    for name, d in params.items():
        where = f"{path}: parameter '{name}'"
        if not isinstance(d, dict) or d.get("type") not in TYPES or "default_value" not in d:
            raise ParameterError(f"{where} needs a type (one of {sorted(TYPES)}) and a default_value")
        unknown = set(d) - {"type", "default_value", "description", "read_only", "validation"}
        if unknown:
            raise ParameterError(f"{where}: unknown keys {sorted(unknown)}")
        val = d.get("validation") or {}
        if not isinstance(val, dict) or any(k not in VALIDATORS for k in val):
            raise ParameterError(f"{where}: validation must map validators ({', '.join(VALIDATORS)}) to arguments")
        spec = ParameterSpec(name, d["type"], d["default_value"], str(d.get("description", "")),
                             bool(d.get("read_only", True)), {k: list(v or []) for k, v in val.items()})
        why = check(spec, spec.default)
        if why:
            raise ParameterError(f"{where}: the default value {why}")
        specs[name] = spec
    return node, specs


def _descriptor(spec: ParameterSpec):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    ptype = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
             "double": ParameterType.PARAMETER_DOUBLE, "string": ParameterType.PARAMETER_STRING,
             "bool_array": ParameterType.PARAMETER_BOOL_ARRAY, "int_array": ParameterType.PARAMETER_INTEGER_ARRAY,
             "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
             "string_array": ParameterType.PARAMETER_STRING_ARRAY}[spec.type]
    extra = spec.explain()
    d = ParameterDescriptor(name=spec.name, type=ptype, read_only=spec.read_only,
                            description=spec.description + (f" ({extra})" if extra else ""),
                            additional_constraints=extra)
    bounds = spec.validation.get("bounds<>") or (
        [spec.validation["gt_eq<>"][0], math.inf] if "gt_eq<>" in spec.validation else None)
    if bounds and spec.type == "double" and all(math.isfinite(b) for b in bounds):
        d.floating_point_range = [FloatingPointRange(from_value=float(bounds[0]), to_value=float(bounds[1]), step=0.0)]
    if bounds and spec.type == "int" and all(math.isfinite(b) for b in bounds):
        d.integer_range = [IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=0)]
    return d


def declare(node, specs: dict[str, ParameterSpec]) -> SimpleNamespace:
    """Declares every parameter of ``specs`` on ``node`` and returns their validated values."""
    from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                                  ParameterUninitializedException)
    from rclpy.parameter import Parameter

    values = {}
    for name, spec in specs.items():
        default = spec.default
        if spec.is_array and not default:
            default = {"bool_array": Parameter.Type.BOOL_ARRAY, "int_array": Parameter.Type.INTEGER_ARRAY,
                       "double_array": Parameter.Type.DOUBLE_ARRAY,
                       "string_array": Parameter.Type.STRING_ARRAY}[spec.type]
        elif spec.type == "double":
            default = float(default)
        try:
            node.declare_parameter(name, default, _descriptor(spec))
            value = node.get_parameter(name).value
        except ParameterUninitializedException:
            value = []
        except (InvalidParameterTypeException, InvalidParameterValueException) as e:
            raise ParameterError(f"parameter '{name}' must be of type {spec.type}"
                                 + (f" and {spec.explain()}" if spec.explain() else "")
                                 + f" ({str(e).rsplit(':', 1)[0]})") from None
        if spec.is_array:
            value = list(value)
        why = check(spec, value)
        if why:
            raise ParameterError(f"parameter '{name}' {why}")
        values[name] = value
    return SimpleNamespace(**values)


def schema_file(package: str, name: str) -> Path:
    """The schema ``params/<name>.yaml`` installed with the Python package ``package``."""
    import importlib.util

    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise ParameterError(f"package '{package}' is not installed")
    return Path(spec.origin).parent / "params" / f"{name}.yaml"


def effective(params_file: dict[str, dict], node: str, name: str, package: str, schema: str):
    """The value a node will start with: its section of a parameters file, else its default."""
    section = params_file.get(node, {})
    if name in section:
        return section[name]
    return load_schema(schema_file(package, schema))[1][name].default


def declare_from(node, schema_file) -> SimpleNamespace:
    """:func:`declare` from a schema file (its top-level key is the node's default name)."""
    return declare(node, load_schema(schema_file)[1])
