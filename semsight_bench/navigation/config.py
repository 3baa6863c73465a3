"""`NavigationConfig`: every navigation default in one typed place (CLI, library, benchmark, callback).

The movement model (step, sensor, frontier and replanning parameters) is not here: it is the
dataset's `SimConfig`, shared with data generation. This holds the protocol (episodes, budget,
seed, policies) and, in ``rule``, the `semsight` rule with its parameters: one dataclass per rule
(`MassPerCostRule`, `FrontierRankRule`, registered by name in `RULES`). Each field is declared with
`params.param` (default, help, constraints), and the validator, the YAML/CLI coercion and the
``navigate`` flags are generated from those fields: a new rule parameter is one field plus the code
that uses it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from semsight_bench.errors import UserError
from semsight_bench.params import build, coerce_fields, field_names, param, validate_fields
from semsight_bench.precision import AUTO, NAVIGATION_PRECISIONS, check_navigation_precision

POLICY_NAMES = ("frontier", "semsight", "oracle")
PQ_SOURCES = ("target", "global", "truth")
#: The predictor's forward pass during navigation: auto (bf16 where the device computes it natively),
#: float32, or bfloat16 autocast; the names of training's precision (`semsight_bench.precision`)
PRECISIONS = NAVIGATION_PRECISIONS
#: Largest step budget: the oracle's "never replan" period lies beyond it (`policies.NO_REPLAN`).
MAX_STEP_BUDGET = 32767


def parse_policies(text: str) -> list[str]:
    """Comma-separated policy names -> list (validated, duplicates removed, order kept)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise UserError("--policies: no policy given")
    for n in names:
        if n not in POLICY_NAMES:
            raise UserError(f"--policies: unknown policy {n!r}; expected one of {', '.join(POLICY_NAMES)}")
    return list(dict.fromkeys(names))


def _check_policies(value: tuple[str, ...], opt: str) -> None:
    parse_policies(",".join(value))


# ------------------------------------------------------------------------------------------ rules
@dataclass(frozen=True)
class RuleConfig:
    """Base of a `semsight` rule's parameters: a frozen dataclass of `param` fields."""

    #: the rule's name (``--semsight-rule`` value, ``rule.name`` in YAML and JSON)
    name: ClassVar[str] = ""

    def __post_init__(self) -> None:
        coerce_fields(self)

    def validate(self) -> RuleConfig:
        """Check every field against its metadata; `UserError` naming the option. Returns self."""
        validate_fields(self)
        return self

    def params(self) -> dict[str, Any]:
        """The parameters, by field name (no name)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_dict(self) -> dict[str, Any]:
        """The nested form: ``{"name": ..., <parameters>}``."""
        return {"name": self.name, **self.params()}


@dataclass(frozen=True)
class MassPerCostRule(RuleConfig):
    """Goal = the unknown cell with the most P_q mass in its window per unit of weighted optimistic cost.

    The cost d: known clear cells 1, known cells of rooms other than the living room and the target
    ``room_cost``, unknown cells ``unknown_cost`` + ``wall_cost`` within ``wall_px`` of a seen wall +
    ``blocked_cost`` x how far the predicted P(wall or outside) exceeds ``blocked_threshold``
    (rescaled to [0, 1]); the score is mass / (d + ``cost_offset_px``), re-decided every ``decide_every``
    steps.
    """

    name: ClassVar[str] = "mass-per-cost"

    mass_window_px: int = param(16, "half-size r of the P_q mass window", ge=0)
    cost_offset_px: float = param(16.0, "cost offset added to the optimistic distance", ge=0)
    unknown_cost: float = param(2.0, "path cost of an unknown cell", ge=1)
    wall_cost: float = param(4.0, "extra cost of an unknown cell near a seen wall", ge=0)
    wall_px: int = param(5, "distance to a seen wall that counts as near", ge=0)
    room_cost: float = param(3.0, "cost of a known cell of another room", ge=1)
    blocked_cost: float = param(20.0, "extra cost of an unknown cell times the predicted probability that it "
                                      "is wall or outside (0 ignores the prediction's walls)", ge=0)
    blocked_threshold: float = param(0.5, "P(wall or outside) below this costs nothing extra; above, the "
                                          "cost rises linearly to --blocked-cost at 1", ge=0, lt=1)
    decide_every: int = param(4, "choose a new goal every k steps", ge=1)


@dataclass(frozen=True)
class FrontierRankRule(RuleConfig):
    """PEANUT-style (v1): frontier clusters scored by the ``window_px`` window mean of P_q times
    ``exp(-d / lambda_px)``, ignoring unknown cells within ``margin_px`` of explored ones."""

    name: ClassVar[str] = "frontier-rank"

    lambda_px: float = param(64.0, "distance scale lambda in px", gt=0)
    window_px: int = param(32, "half-size r of the P_q window around frontier cells", ge=0)
    margin_px: float = param(0.0, "ignore unknown cells within this distance of explored ones", ge=0)


#: The `semsight` rules by name; a new rule is a `RuleConfig` subclass registered here, and its policy class
#: in `semsight_bench.navigation.policies.RULE_POLICIES`.
RULES: dict[str, type[RuleConfig]] = {r.name: r for r in (MassPerCostRule, FrontierRankRule)}
SEMSIGHT_RULES = tuple(RULES)
#: The rule `NavigationConfig` uses when none is named (the best rule measured).
DEFAULT_RULE = MassPerCostRule.name


def default_rule() -> RuleConfig:
    """The default rule with its defaults (looked up in `RULES` by name)."""
    return RULES[DEFAULT_RULE]()


def make_rule(spec: Any, flat: Mapping[str, Any] | None = None, where: str = "navigation") -> RuleConfig:
    """A rule from its name, nested mapping (``{"name": ..., <parameters>}``), instance or None (the
    default), with ``flat`` (top-level parameter keys, the pre-nesting form) applied on top; a key of
    another rule than the selected one is refused."""
    flat = dict(flat or {})
    nested: dict[str, Any] = {}
    if isinstance(spec, Mapping):
        nested = dict(spec)
        spec = nested.pop("name", None) or DEFAULT_RULE
    if spec is None:
        spec = default_rule()
    if isinstance(spec, RuleConfig):
        cls, base = type(spec), spec.params()
    elif isinstance(spec, str) and spec in RULES:
        cls, base = RULES[spec], {}
    else:
        raise UserError(f"--semsight-rule: expected one of {', '.join(RULES)}, got {spec!r}")
    for key in flat:
        owners = [name for name, c in RULES.items() if key in field_names(c)]
        if key not in field_names(cls) and owners:
            raise UserError(f"{where}: {key} is a parameter of rule {' / '.join(owners)}, not of the "
                            f"selected rule {cls.name} (set rule: {owners[0]}, or remove {key})")
        if key in nested:
            raise UserError(f"{where}: {key} given twice (in rule and at the top level)")
    return build(cls, {**base, **nested, **flat}, f"{where}: rule {cls.name}")


def _parse_rule(value: Any) -> Any:
    """``rule`` given by name: that rule with its defaults (an unknown name is left for `validate`)."""
    return RULES[value]() if value in RULES else value


def _check_rule(value: Any, opt: str) -> None:
    if not isinstance(value, RuleConfig) or value.name not in RULES:
        raise UserError(f"{opt}: expected one of {', '.join(RULES)}, got {getattr(value, 'name', value)!r}")
    value.validate()


# -------------------------------------------------------------------------------------- protocol
@dataclass(frozen=True)
class NavigationConfig:
    """Navigation protocol and the `semsight` rule (distances in px, ``*_every`` in steps).

    ``rule`` picks how `semsight` uses P_q, with its parameters (`MassPerCostRule`, the default, or
    `FrontierRankRule`); the constructor also takes a rule name or its nested mapping. ``pq_source``:
    ``target`` head, ``global`` head channel q, or ``truth`` (the true mask of q on unknown cells: no
    predictor needed).
    """

    episodes: int = param(100, "number of episodes", ge=1)
    max_steps: int = param(300, "step budget per episode", ge=1, le=MAX_STEP_BUDGET)
    seed: int = param(0, "episode-list seed")
    policies: tuple[str, ...] = param(POLICY_NAMES, f"comma-separated subset of {','.join(POLICY_NAMES)}",
                                      parse=parse_policies, check=_check_policies)
    layouts: int | None = param(None, "use only the first N layouts of the split", ge=1)
    rule: RuleConfig = param(default_factory=default_rule, flag="--semsight-rule", choices=SEMSIGHT_RULES,
                             parse=_parse_rule, check=_check_rule,
                             help="how semsight uses P_q (frontier-rank = the v1 PEANUT-style ranking); "
                                  "each rule's parameters below")
    pq_source: str = param("target", "semsight's P_q: the target head, the global head's q channel, or truth "
                                     "(the true mask of q on unknown cells; no predictor needed)",
                           choices=PQ_SOURCES)
    repredict_every: int = param(10, "semsight: refresh P_q at most every k steps", ge=1)
    batch_size: int = param(32, "predictor batch size", ge=1)
    lockstep: int = param(64, "semsight episodes advanced together", ge=1)
    render: int = param(0, "write trajectory PNGs of the first K episodes", ge=0, metavar="K")
    precision: str = param(AUTO, "the predictor's forward pass: auto (bf16 autocast where the device "
                                 "computes bf16 natively, float32 elsewhere), 32-true, or bf16-mixed",
                           choices=PRECISIONS, check=check_navigation_precision)

    def __post_init__(self) -> None:
        coerce_fields(self)
        if isinstance(self.rule, Mapping):
            object.__setattr__(self, "rule", make_rule(self.rule, where="rule"))

    def validate(self) -> NavigationConfig:
        """Check every field (and the rule's) against its metadata; `UserError` naming the option
        (``--kebab-case``) of the first bad one. Returns self."""
        validate_fields(self)
        return self

    def with_(self, **changes: Any) -> NavigationConfig:
        """A validated copy with ``changes`` applied: fields, or parameters of the selected rule by name
        (``with_(blocked_cost=0.0)``); ``rule="frontier-rank"`` switches to that rule's defaults."""
        current = {f.name: getattr(self, f.name) for f in fields(self)}
        return type(self).from_dict({**current, **changes}, "with_")

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON, YAML): policies as a list, the rule nested as ``{"name": ..., <parameters>}``."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["policies"] = list(self.policies)
        d["rule"] = self.rule.to_dict()
        return d

    def to_flat_dict(self) -> dict[str, Any]:
        """The pre-nesting layout of `to_dict` (``rule`` a name; every rule's parameters at the top level, the
        selected rule's values, the other rules' defaults): for keys that must equal ones stored before."""
        d = self.to_dict()
        d["rule"] = self.rule.name
        for cls in RULES.values():
            if cls is not type(self.rule):
                d.update({k: v for k, v in cls().params().items() if k not in d})
        d.update(self.rule.params())
        return d

    @classmethod
    def accepted_keys(cls) -> set[str]:
        """Every key `from_dict` accepts: the fields and, flat, every rule's parameter names."""
        return set(field_names(cls)) | {k for r in RULES.values() for k in field_names(r)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, where: str = "navigation") -> NavigationConfig:
        """Build and validate from a mapping; unknown keys raise `UserError` naming ``where`` and the key.

        ``rule`` is a name or the nested ``{"name": ..., <parameters>}``; a rule's parameters may also be
        given at the top level (``rule: frontier-rank``, ``lambda_px: 32``: the pre-nesting form). A
        parameter of a rule other than the selected one is refused.
        """
        data = dict(data or {})
        unknown = sorted(set(data) - cls.accepted_keys())
        if unknown:
            raise UserError(f"{where}: unknown key(s) {', '.join(unknown)}; "
                            f"known: {', '.join(sorted(cls.accepted_keys()))}")
        protocol = set(field_names(cls))
        flat = {k: data.pop(k) for k in list(data) if k not in protocol}
        data["rule"] = make_rule(data.get("rule"), flat, where)
        return build(cls, data, where).validate()


__all__ = ["DEFAULT_RULE", "MAX_STEP_BUDGET", "POLICY_NAMES", "PQ_SOURCES", "PRECISIONS", "RULES",
           "SEMSIGHT_RULES", "FrontierRankRule", "MassPerCostRule", "NavigationConfig", "RuleConfig",
           "default_rule", "make_rule", "parse_policies"]
