"""Typed configuration of cupball, loaded from a ROS 2 parameter YAML file.

The same file is the ROS parameter file of every node and the configuration of the batch
simulator: ``Config.to_flat`` gives the dotted ROS parameter names and values,
``Config.from_flat`` rebuilds the configuration from them. Every value is validated here,
at the boundary, with a ``ValueError`` that names the parameter and the value.
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

DEFAULT_CONFIG = Path(__file__).with_name("cupball.yaml")

#: Names of the seven states of the full model, paper equation (5).
STATE_NAMES = ("x", "xdot", "phi", "phidot", "x_ref", "xdot_ref", "F")
#: The states penalised in the hold phase (paper section 3.3).
COST_STATES = ("x", "xdot", "phi", "phidot")


#: Largest sensory delay (steps of dt). The delay-augmented problem has 7 + 4 d states (4
#: sensed channels) and its cost matrices take N (7 + 4 d)^2 doubles: 68 MB at d = 50, N = 200.
MAX_DELAY_STEPS = 50


def _require(ok: bool, name: str, value: Any, expected: str) -> None:
    if not ok:
        raise ValueError(f"{name} = {value!r}: expected {expected}")


def _finite(name: str, value: float) -> None:
    _require(isinstance(value, (int, float)) and math.isfinite(value), name, value, "a finite number")


def _positive(name: str, value: float) -> None:
    _finite(name, value)
    _require(value > 0, name, value, "a positive number")


def _non_negative_list(name: str, values: list[float], length: int) -> None:
    _require(len(values) == length, name, values, f"{length} values")
    for i, v in enumerate(values):
        _finite(f"{name}[{i}]", v)
        _require(v >= 0, f"{name}[{i}]", v, "a non-negative number")


@dataclass(frozen=True)
class ModelParams:
    """Physical parameters of the cart-pendulum-impedance model (paper section 3.1)."""

    cart_mass_kg: float = 1.9
    ball_mass_kg: float = 1.1
    arm_mass_kg: float = 0.5
    ref_mass_kg: float = 0.5
    length_m: float = 0.5
    gravity_m_per_s2: float = 9.81
    k_h_n_per_m: float = 50.0
    b_h_n_s_per_m: float = 8.0
    tau_s: float = 0.03
    coupling: float = 1.0

    def __post_init__(self) -> None:
        for f in ("cart_mass_kg", "ball_mass_kg", "arm_mass_kg", "ref_mass_kg", "length_m",
                  "gravity_m_per_s2", "tau_s"):
            _positive(f"model.{f}", getattr(self, f))
        for f in ("k_h_n_per_m", "b_h_n_s_per_m", "coupling"):
            _finite(f"model.{f}", getattr(self, f))
            _require(getattr(self, f) >= 0, f"model.{f}", getattr(self, f), "a non-negative number")


@dataclass(frozen=True)
class TaskParams:
    """The transport task: distance, movement time per block, hold, time step."""

    distance_m: float = 0.25
    blocks: list[int] = field(default_factory=lambda: [3, 4])
    movement_times_s: list[float] = field(default_factory=lambda: [1.50, 1.36])
    hold_s: float = 0.5
    dt_s: float = 0.01
    discretisation: str = "euler"

    def __post_init__(self) -> None:
        for f in ("distance_m", "hold_s", "dt_s"):
            _positive(f"task.{f}", getattr(self, f))
        _require(len(self.blocks) > 0 and len(set(self.blocks)) == len(self.blocks), "task.blocks",
                 self.blocks, "one or more distinct block numbers")
        _require(len(self.movement_times_s) == len(self.blocks), "task.movement_times_s",
                 self.movement_times_s, f"one movement time per block ({len(self.blocks)} values)")
        for i, v in enumerate(self.movement_times_s):
            _positive(f"task.movement_times_s[{i}]", v)
        _require(self.discretisation in ("euler", "zoh"), "task.discretisation",
                 self.discretisation, "'euler' or 'zoh'")

    def movement_s(self, block: int) -> float:
        """Movement duration (s) of an experimental block (``task.blocks``)."""
        _require(block in self.blocks, "block", block, f"one of task.blocks {self.blocks}")
        return self.movement_times_s[self.blocks.index(block)]


@dataclass(frozen=True)
class SensingParams:
    """Which states are sensed, with what delay (steps of dt) and noise (sd, state units)."""

    delay_steps: int = 5
    observed: list[str] = field(default_factory=lambda: ["x", "xdot", "phi", "phidot"])
    sensory_std: list[float] = field(default_factory=lambda: [0.01, 0.1, 0.02, 0.2])

    def __post_init__(self) -> None:
        _require(isinstance(self.delay_steps, int) and 0 <= self.delay_steps <= MAX_DELAY_STEPS,
                 "sensing.delay_steps", self.delay_steps,
                 f"an integer in 0..{MAX_DELAY_STEPS} (the solver's problem grows with its square)")
        _require(len(self.observed) > 0, "sensing.observed", self.observed, "at least one state")
        for name in self.observed:
            _require(name in STATE_NAMES[:4] or name == "F", "sensing.observed", self.observed,
                     f"names among {STATE_NAMES[:4] + ('F',)} (states every internal model has)")
        _require(len(set(self.observed)) == len(self.observed), "sensing.observed",
                 self.observed, "no repeated names")
        _non_negative_list("sensing.sensory_std", self.sensory_std, len(self.observed))


@dataclass(frozen=True)
class NoiseParams:
    """Motor, process and internal estimation noise (paper equations 6, 8 and 13)."""

    motor_scale: float = 0.5
    process_std: list[float] = field(default_factory=lambda: [0.0] * 6 + [1.0])
    estimation_std: list[float] = field(
        default_factory=lambda: [0.001, 0.001, 0.002, 0.002, 0.0, 0.0, 0.01])

    def __post_init__(self) -> None:
        _finite("noise.motor_scale", self.motor_scale)
        _require(self.motor_scale >= 0, "noise.motor_scale", self.motor_scale, "a non-negative number")
        _non_negative_list("noise.process_std", self.process_std, len(STATE_NAMES))
        _non_negative_list("noise.estimation_std", self.estimation_std, len(STATE_NAMES))


@dataclass(frozen=True)
class CostParams:
    """Quadratic cost: effort weight R and hold-phase weights on x, xdot, phi, phidot."""

    effort_weight: float = 1.0
    hold_steps: int = 50
    hold_weights: list[float] = field(
        default_factory=lambda: [5623.413251903491, 224.9365300761397, 1405.8533129758728, 56.23413251903492])

    def __post_init__(self) -> None:
        _positive("cost.effort_weight", self.effort_weight)
        _require(isinstance(self.hold_steps, int) and self.hold_steps >= 1, "cost.hold_steps",
                 self.hold_steps, "a positive integer")
        _non_negative_list("cost.hold_weights", self.hold_weights, len(COST_STATES))


@dataclass(frozen=True)
class SolverParams:
    """Stopping rule of the coupled control/estimation iteration."""

    rel_tol: float = 1e-10
    max_iter: int = 500

    def __post_init__(self) -> None:
        _positive("solver.rel_tol", self.rel_tol)
        _require(isinstance(self.max_iter, int) and self.max_iter >= 1, "solver.max_iter",
                 self.max_iter, "a positive integer")


SECTIONS = {"model": ModelParams, "task": TaskParams, "sensing": SensingParams,
            "noise": NoiseParams, "cost": CostParams, "solver": SolverParams}


@dataclass(frozen=True)
class Config:
    """The whole parameter set of one cupball run (all sections)."""

    model: ModelParams = field(default_factory=ModelParams)
    task: TaskParams = field(default_factory=TaskParams)
    sensing: SensingParams = field(default_factory=SensingParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    cost: CostParams = field(default_factory=CostParams)
    solver: SolverParams = field(default_factory=SolverParams)

    def __post_init__(self) -> None:
        hold_points = round(self.task.hold_s / self.task.dt_s)
        _require(self.cost.hold_steps <= hold_points + 1, "cost.hold_steps", self.cost.hold_steps,
                 f"at most the hold phase plus its first point ({hold_points + 1} points of dt)")

    def to_flat(self) -> dict[str, Any]:
        """Dotted ROS parameter names (``section.field``) and their values."""
        return {f"{s}.{f.name}": getattr(getattr(self, s), f.name)
                for s in SECTIONS for f in dataclasses.fields(getattr(self, s))}

    @classmethod
    def from_flat(cls, flat: dict[str, Any]) -> "Config":
        """Build from dotted names; names not given keep their defaults, unknown names raise."""
        sections: dict[str, dict[str, Any]] = {s: {} for s in SECTIONS}
        for key, value in flat.items():
            section, _, name = key.partition(".")
            if not (section in SECTIONS and name in _field_types(SECTIONS[section])):
                # the known names (a default Config) are listed only when the check fails
                _require(False, key, value, f"a known parameter (one of {sorted(cls().to_flat())})")
            sections[section][name] = _coerce(key, value, _field_types(SECTIONS[section])[name])
        return cls(**{s: SECTIONS[s](**kw) for s, kw in sections.items()})

    def replace(self, **dotted: Any) -> "Config":
        """A copy with some dotted parameters changed, e.g. ``replace(**{"sensing.delay_steps": 0})``."""
        return Config.from_flat({**self.to_flat(), **dotted})


def _field_types(section: type) -> dict[str, Any]:
    return {f.name: f.type for f in dataclasses.fields(section)}


def _coerce(name: str, value: Any, annotation: str) -> Any:
    """Check a YAML/ROS value against the dataclass annotation; ints are accepted as floats."""
    kind = str(annotation)
    if kind == "float":
        _require(isinstance(value, (int, float)) and not isinstance(value, bool), name, value, "a number")
        return float(value)
    if kind == "int":
        _require(isinstance(value, int) and not isinstance(value, bool), name, value, "an integer")
        return value
    if kind == "str":
        _require(isinstance(value, str), name, value, "a string")
        return value
    if kind == "list[int]":
        _require(isinstance(value, (list, tuple)) and all(
            isinstance(v, int) and not isinstance(v, bool) for v in value), name, value,
            "a list of integers")
        return list(value)
    if kind == "list[float]":
        _require(isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value), name, value,
            "a list of numbers")
        return [float(v) for v in value]
    if kind == "list[str]":
        _require(isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value),
                 name, value, "a list of strings")
        return list(value)
    raise TypeError(f"unsupported annotation {annotation} of {name}")  # pragma: no cover


def flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> dotted names (``{"a": {"b": 1}}`` -> ``{"a.b": 1}``)."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def nest(flat: dict[str, Any]) -> dict[str, Any]:
    """Dotted names -> nested mapping, the inverse of ``flatten``."""
    tree: dict[str, Any] = {}
    for key, value in flat.items():
        *path, leaf = key.split(".")
        node = tree
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


class ParameterLoader(yaml.SafeLoader):
    """YAML as the ROS parameter parser reads it: ``1.0e6`` (no exponent sign) is a float,
    as in YAML 1.2 (PyYAML's YAML 1.1 rule makes it a string), and a key given twice in one
    mapping is an error naming the key and its line (PyYAML keeps the last value silently)."""


ParameterLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$"),
    list("-+.0123456789"))


def _mapping_without_duplicates(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict:
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"key {key!r} is given twice (lines {seen[key]} and "
                f"{key_node.start_mark.line + 1}); remove one", key_node.start_mark)
        seen[key] = key_node.start_mark.line + 1
    return loader.construct_mapping(node)


ParameterLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)


def _parameter_tree(path: Path) -> dict[str, Any]:
    """Dotted parameters of a ROS 2 parameter file (every ``<node>: ros__parameters:`` section
    merged: ``/**`` first, then named nodes such as ``controller:``) or of a plain mapping."""
    try:
        tree = yaml.load(path.read_text(encoding="utf-8"), Loader=ParameterLoader)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text (UTF-8) YAML file: {exc.reason} at byte {exc.start}") from exc
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read the configuration: {exc}") from exc
    if not isinstance(tree, dict):
        raise ValueError(f"{path}: expected a YAML mapping, got {type(tree).__name__}")
    nodes = {k: v for k, v in tree.items() if isinstance(v, dict) and "ros__parameters" in v}
    if not nodes:
        return flatten(tree)
    flat: dict[str, Any] = {}
    for node in sorted(nodes, key=lambda k: k != "/**"):
        params = nodes[node]["ros__parameters"]
        if not isinstance(params, dict):
            raise ValueError(f"{path}: {node}: ros__parameters holds no parameters")
        flat.update(flatten(params))
    return flat


def load_parameter_file(path: str | Path | None = None) -> tuple[Config, dict[str, Any]]:
    """Split a parameter file into the configuration (the sections of ``SECTIONS``) and the
    other parameters by dotted name (components' own, e.g. ``pd.kp``; ``run_graph`` checks
    that a component of the run declares each). Raises ``ValueError`` naming the file."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    flat = _parameter_tree(path)
    config = {k: v for k, v in flat.items() if k.partition(".")[0] in SECTIONS}
    others = {k: v for k, v in flat.items() if k not in config}
    try:
        return Config.from_flat(config), others
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def load_config(path: str | Path | None = None) -> Config:
    """Load the configuration of a ROS 2 parameter file (``/**: ros__parameters: ...``) or a
    plain YAML mapping; a file with other parameters (a component's) is refused, naming them
    (``load_parameter_file`` returns those too).

    Raises ``ValueError`` naming the file when it cannot be read or a parameter is invalid.
    """
    cfg, others = load_parameter_file(path)
    if others:
        raise ValueError(f"{path}: parameters {sorted(others)} are not configuration (sections "
                         f"{sorted(SECTIONS)}); components' parameters are read where a run is "
                         "started (cupball_bringup.run, run_graph)")
    return cfg


#: One-line descriptions of the parameters (ROS parameter descriptors, docs/parameters.md).
PARAMETER_DOCS = {
    "model.cart_mass_kg": "cart (cup) mass M, kg",
    "model.ball_mass_kg": "ball (pendulum) mass m, kg",
    "model.arm_mass_kg": "arm mass M_arm, kg",
    "model.ref_mass_kg": "muscle-driven reference mass M_ref, kg",
    "model.length_m": "pendulum length l, m",
    "model.gravity_m_per_s2": "gravity g, m/s^2",
    "model.k_h_n_per_m": "arm stiffness k_h, N/m",
    "model.b_h_n_s_per_m": "arm damping b_h, N s/m",
    "model.tau_s": "muscle time constant tau, s",
    "model.coupling": "cart-pendulum coupling G (1 = physical, 0 = rigid)",
    "task.distance_m": "start-to-target distance, m",
    "task.blocks": "experimental blocks that can be simulated",
    "task.movement_times_s": "movement duration of each block of task.blocks, s",
    "task.hold_s": "hold at the target after the movement, s",
    "task.dt_s": "time step, s (100 Hz loop at 0.01)",
    "task.discretisation": "euler (paper eq. 9) or zoh (exact zero-order hold)",
    "sensing.delay_steps": "sensory delay, steps of dt",
    "sensing.observed": "sensed state channels",
    "sensing.sensory_std": "sensory noise sd per sensed channel, state units",
    "noise.motor_scale": "signal-dependent motor noise: sd of eps in B(1 + c eps)u, dimensionless",
    "noise.process_std": "additive process noise sd per state, state units per s (C0 = dt diag)",
    "noise.estimation_std": "internal estimation noise sd per state and step, state units",
    "cost.effort_weight": "effort weight R",
    "cost.hold_steps": "time points at the end of the horizon with a state cost",
    "cost.hold_weights": "state cost weights on x, xdot, phi, phidot in the hold",
    "solver.rel_tol": "relative cost change that stops the kalman_lqg iteration",
    "solver.max_iter": "iteration cap of kalman_lqg",
}
