"""The `semsight-bench benchmark` YAML: schema, inheritance, defaults, validation and expansion into runs.

A benchmark config names a dataset (generated or reused), the predictors to train and compare
(architecture x supervision mode x seed), how to train them, and the navigation protocol. Model
entries are LightningCLI blocks (``class_path``/``init_args``, the text ``fit --config`` takes).
A file may ``extends:`` another and list only what differs (`load_raw`); a model entry may copy
another's network with ``like: NAME``. Every key of every section is checked before any work starts,
against the class or dataclass it configures (``Trainer``, ``ExplorationDataModule``, the model's
``__init__``, `SimConfig`, `ProceduralConfig`, `NavigationConfig`): an unknown key is one line naming
its YAML path and the closest known key.
"""

from __future__ import annotations

import copy
import hashlib
import inspect
import json
import re
from collections.abc import Callable, Collection, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml
from lightning.pytorch import Trainer

from datamodules import ExplorationDataModule
from predictors.loss import SUPERVISION_MODES
from predictors.registry import resolve_predictor_class
from semsight_bench.dataset.generate import GenerateConfig
from semsight_bench.errors import UserError
from semsight_bench.figure_data import write_figures
from semsight_bench.floorplans.frame import FrameConfig
from semsight_bench.floorplans.procedural import ProceduralConfig
from semsight_bench.navigation.config import NavigationConfig
from semsight_bench.params import unknown_key
from semsight_bench.precision import AUTO, resolve_precision
from semsight_bench.sim import SimConfig

TOP_KEYS = {"name", "data", "datamodule", "trainer", "seeds", "models", "navigation", "figures", "datasets",
            "cross_test", "test", "overrides"}
#: Keys a config file may use beside TOP_KEYS; `load_raw` consumes them, so a parsed mapping never has them.
INHERIT_KEYS = ("extends", "drop_models")
#: Name of the ``data`` section among the benchmark's datasets (``datasets`` adds others by name).
MAIN_DATA = "main"

class PlainDumper(yaml.SafeDumper):
    """Safe YAML without anchors/aliases: a resolved config (YAML merge keys share objects) prints in full."""

    def ignore_aliases(self, data) -> bool:  # noqa: ANN001 - PyYAML's signature
        return True

DATA_KEYS = {"source", "layouts", "seed", "workers", "layouts_per_shard", "splits", "sim", "dir", "rplan_dir",
             "r2v_dir", "procedural", "frame"}
#: ``data`` keys whose default is `GenerateConfig`'s (the class that receives them).
DATA_GENERATE_KEYS = ("layouts", "seed", "splits", "layouts_per_shard")
DATA_SOURCES = ("procedural", "rplan", "r2v")
#: The benchmark's own default of ``data.workers`` (generation processes; the generate command's is 1).
DATA_WORKERS = 2
MODEL_KEYS = {"name", "class_path", "init_args", "seeds", "supervision", "train", "train_data", "trainer"}
#: What ``like: NAME`` copies from the named entry (its own keys are merged over these).
LIKE_KEYS = ("class_path", "init_args")
#: ``Trainer`` arguments the benchmark sets itself (per run folder).
TRAINER_RESERVED = ("default_root_dir", "logger", "callbacks")
#: ``ExplorationDataModule`` arguments the benchmark sets itself (``data.dir`` / the run's seed).
DATAMODULE_RESERVED = {"data_dir": "use data.dir", "seed": "it is each run's seed, from seeds"}
#: ``navigation:`` keys of the benchmark's own; every other key is a `NavigationConfig` field (`nav_keys`).
NAV_OWN_KEYS = ("split", "predictors", "pq_sources")
#: `NavigationConfig` fields the YAML does not offer: the benchmark sets P_q per job from ``pq_sources``.
NAV_HIDDEN_FIELDS = ("pq_source", "layouts")
#: `NavigationConfig` fields the runner reads per job; filled from the dataclass's defaults when absent.
NAV_JOB_KEYS = ("episodes", "max_steps", "seed", "policies", "render")
NAV_PQ_SOURCES = ("target", "global", "truth")
FIG_KEYS = {"samples", "enabled"}


#: The trainer keys that can change the scores of a run that is not trained (its device, precision and
#: test-split limit); the schedule, logging and monitoring keys cannot.
SCORING_KEYS = ("accelerator", "devices", "precision", "limit_test_batches", "deterministic")


@dataclass(frozen=True)
class RunSpec:
    """One trained (or fitted) predictor of the benchmark: a model entry x supervision x seed."""

    name: str  # display name, e.g. "PSPNet" or "PSPNet[observed]"
    model_class: str  # the entry's class_path, as written
    init_args: dict[str, Any]
    seed: int
    train: bool  # False: evaluate without training (non-learned baselines)
    train_data: str = MAIN_DATA  # the dataset (by name) it is trained and tested on
    trainer: dict[str, Any] = field(default_factory=dict)  # per-model overrides of the trainer section

    @property
    def run_id(self) -> str:
        safe = self.name.replace("[", "-").replace("]", "").replace("/", "_")
        return f"{safe}-seed{self.seed}"

    def trainer_config(self, base: dict[str, Any]) -> dict[str, Any]:
        """The benchmark's trainer section with this model's overrides applied."""
        return {**base, **self.trainer}

    def fingerprint(self, trainer: dict[str, Any], datamodule: dict[str, Any], data_id: str,
                    learned: bool = True) -> str:
        """Hash of everything that determines this run's result (used to decide reuse on rerun); a run that
        is not trained (``learned`` false) keeps only the trainer keys its scoring reads (`SCORING_KEYS`),
        so a changed schedule re-trains the learned models and reuses the baselines."""
        trainer = self.trainer_config(trainer)
        if not learned:
            trainer = {k: v for k, v in trainer.items() if k in SCORING_KEYS}
        blob = json.dumps({"model": self.model_class, "init": self.init_args, "seed": self.seed,
                           "train": self.train, "trainer": trainer, "dm": datamodule,
                           "data": data_id}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class BenchmarkConfig:
    name: str
    data: dict[str, Any]
    datamodule: dict[str, Any]
    trainer: dict[str, Any]
    seeds: list[int]
    models: list[dict[str, Any]]
    navigation: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    source_path: str | None = None
    datasets: dict[str, dict[str, Any]] = field(default_factory=dict)  # extra datasets by name
    cross_test: bool = False  # also score every run on the other datasets (val, then test unless test: false)
    test: bool = True  # false: a selection run, scored on the validation split only (the test split unread)
    overrides: list[str] = field(default_factory=list)  # the --set KEY=VALUE items applied, in order

    def all_data(self) -> dict[str, dict[str, Any]]:
        """Every dataset by name: ``main`` (the ``data`` section) first, then ``datasets``."""
        return {MAIN_DATA: self.data, **self.datasets}

    def runs(self) -> list[RunSpec]:
        """Expand the model entries into runs (supervision ablations x seeds), in config order."""
        out: list[RunSpec] = []
        for m in self.models:
            modes = m.get("supervision")
            mode_list: list[str | None] = [None] if modes is None else \
                list(modes if isinstance(modes, list) else [modes])
            train = bool(m.get("train", True))
            for mode in mode_list:
                init = copy.deepcopy(m.get("init_args") or {})
                name = entry_name(m)
                if mode is not None:
                    init["supervision"] = mode
                    if len(mode_list) > 1:
                        name = f"{name}[{mode}]"
                for seed in (m.get("seeds") or self.seeds) if train else [0]:
                    out.append(RunSpec(name, m["class_path"], init, int(seed), train,
                                       m.get("train_data", MAIN_DATA), dict(m.get("trainer") or {})))
        return out

    def resolved(self) -> dict[str, Any]:
        """The whole config as one plain mapping (inheritance resolved, defaults filled): OUT/config.yaml."""
        out = {"name": self.name, "data": self.data, "datasets": self.datasets, "cross_test": self.cross_test,
               "test": self.test, "datamodule": self.datamodule, "trainer": self.trainer, "seeds": self.seeds,
               "models": self.models, "navigation": self.navigation, "figures": self.figures}
        if self.overrides:  # a record only: their values are already in the sections above
            out["overrides"] = list(self.overrides)
        return out


# ------------------------------------------------------------------------------- --set overrides
#: YAML 1.2 floats that PyYAML (YAML 1.1) reads as strings: ``1e-3``, ``5E4`` (no dot in the mantissa).
_FLOAT_12 = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+")


def parse_override(item: str) -> tuple[list[str], Any]:
    """``"a.b.0.c=VALUE"`` -> (["a", "b", "0", "c"], VALUE parsed as a YAML scalar or flow collection).

    ``1e-3`` is read as a float (YAML 1.2), not PyYAML's string, so ``lr=1e-3`` means what it says;
    quote a value (``name='10'``) to keep it a string.
    """
    key, sep, text = item.partition("=")
    path = key.strip().split(".")
    if not sep or not all(path):
        raise UserError(f"--set {item!r}: expected KEY=VALUE with a dotted KEY, e.g. trainer.max_steps=50")
    if _FLOAT_12.fullmatch(text.strip()):
        return path, float(text)
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UserError(f"--set {item!r}: value is not valid YAML ({str(exc).splitlines()[0]})") from None
    return path, value


def apply_overrides(raw: Any, overrides: Sequence[str]) -> Any:
    """A copy of the loaded YAML mapping with each ``--set KEY=VALUE`` applied, in order, before validation.

    Mapping keys are created as needed (``navigation.episodes=10`` works without a navigation
    section), but not under a section the config sets to null (``navigation: null``, switched off: a key
    under it would silently switch it on); an integer component indexes a list
    (``models.0.init_args.lr=1e-3``). A path through a scalar, or an index outside its list, is a one-line
    error naming the override.
    """
    if not overrides:
        return raw
    if not isinstance(raw, dict):
        raise UserError("--set: the config's top level must be a mapping")
    out = copy.deepcopy(raw)
    for item in overrides:
        path, value = parse_override(item)
        node: Any = out  # always a mapping or a list
        for depth, part in enumerate(path):
            last = depth == len(path) - 1
            key: Any = part
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    where = ".".join(path[:depth]) or "the top level"
                    raise UserError(f"--set {item!r}: {where} is a list of {len(node)}; {part!r} is not "
                                    f"an index 0..{len(node) - 1}")
                key = int(part)
            elif not last and part in node and node[part] is None:  # navigation: null, switched off
                where = ".".join(path[:depth + 1])
                raise UserError(f"--set {item!r}: {where} is null in the config (switched off); set it "
                                f"whole to switch it on, e.g. --set '{where}={{{path[depth + 1]}: ...}}'")
            elif not last and part not in node:
                node[part] = {}
            if last:
                node[key] = value
            elif isinstance(node[key], (dict, list)):
                node = node[key]
            else:
                raise UserError(f"--set {item!r}: {'.'.join(path[:depth + 1])} is {node[key]!r}, "
                                "not a mapping or list")
    return out


# ------------------------------------------------------------------------- extends, drop_models, like
def entry_name(entry: Any) -> Any:
    """A model entry's name: ``name``, else its ``class_path`` (what runs, tables and ``like`` call it)."""
    return entry.get("name", entry.get("class_path")) if isinstance(entry, dict) else None


def _same(a: Any, b: Any) -> bool:
    """Equal values of the same types, recursively (Lightning tells ``1``, ``1.0`` and ``true`` apart)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _merge(old: Any, new: Any, path: str, where: str, origin: str) -> Any:
    """``new`` over ``old``: mappings merge key by key, anything else replaces; a value equal to the one it
    would replace is refused (``where``: the file that writes it, ``origin``: the one it inherits from)."""
    if isinstance(old, dict) and isinstance(new, dict):
        if not new and old:
            raise UserError(f"{where}: {path}: an empty mapping changes nothing it inherits from {origin} "
                            "(mappings merge key by key; null replaces the whole value)")
        out = copy.deepcopy(old)
        for key, value in new.items():
            sub = f"{path}.{key}"
            out[key] = _merge(old[key], value, sub, where, origin) if key in old else copy.deepcopy(value)
        return out
    if _same(old, new):
        raise UserError(f"{where}: {path}: equals the value it inherits from {origin}; remove it "
                        "(a derived config lists only what differs)")
    return copy.deepcopy(new)


def _merge_models(inherited: Any, child: Any, where: str, origin: str) -> list[Any]:
    """Child model entries over inherited ones: one of an inherited name merges into it, others are added."""
    if not isinstance(child, list):
        raise UserError(f"{where}: models: must be a list of model entries")
    out = copy.deepcopy(inherited) if isinstance(inherited, list) else []
    for entry in child:
        name = entry_name(entry)
        index = next((i for i, m in enumerate(out) if name is not None and entry_name(m) == name), None)
        if index is None:
            out.append(copy.deepcopy(entry))
            continue
        path = f"models[{name}]"
        if not set(entry) - {"name"}:
            raise UserError(f"{where}: {path}: lists nothing that differs from the entry inherited from "
                            f"{origin}; remove it")
        out[index] = _merge(out[index], {k: v for k, v in entry.items() if k != "name"}, path, where, origin)
    return out


def _merge_child(parent: dict[str, Any], child: dict[str, Any], drops: Any, where: str,
                 origin: str) -> dict[str, Any]:
    """The mapping of a file that extends ``parent``: ``drop_models`` applied, then ``child`` merged."""
    out = copy.deepcopy(parent)
    if drops is not None:
        names = [entry_name(m) for m in out.get("models") or [] if isinstance(m, dict)]
        if not isinstance(drops, list) or not all(isinstance(d, str) for d in drops):
            raise UserError(f"{where}: drop_models: must be a list of model names, got {drops!r}")
        for d in drops:
            if d not in names:
                raise UserError(f"{where}: drop_models: {d!r} is not a model inherited from {origin} "
                                f"({', '.join(map(str, names))})")
        out["models"] = [m for m in out.get("models") or [] if entry_name(m) not in drops]
    for key, value in child.items():
        if key == "models":
            out["models"] = _merge_models(out.get("models"), value, where, origin)
        elif key in out:
            out[key] = _merge(out[key], value, key, where, origin)
        else:
            out[key] = copy.deepcopy(value)
    return out


def resolve_likes(models: Any, where: str) -> Any:
    """Entries with ``like: NAME`` replaced by NAME's class_path and init_args, their own keys merged over
    them (init_args key by key); a key equal to what ``like`` gives is refused, as in a derived file."""
    if not isinstance(models, list) or not any(isinstance(m, dict) and "like" in m for m in models):
        return models
    by_name = {entry_name(m): m for m in models if isinstance(m, dict)}

    def resolve(entry: dict[str, Any], chain: tuple[str, ...]) -> dict[str, Any]:
        if "like" not in entry:
            return entry
        name, target = entry.get("name"), entry["like"]
        if not isinstance(name, str):
            raise UserError(f"{where}: models: an entry with like: {target!r} needs its own name")
        path = f"models[{name}]"
        if not isinstance(target, str) or target not in by_name:
            raise UserError(f"{where}: {path}: like: {target!r} names no model entry "
                            f"({', '.join(str(n) for n in by_name if n != name)})")
        if target in chain or target == name:
            raise UserError(f"{where}: {path}: like: cycle {' -> '.join((*chain, name, target))}")
        base = resolve(by_name[target], (*chain, name))
        own = {k: v for k, v in entry.items() if k not in ("like", "name")}
        merged = _merge({k: base[k] for k in LIKE_KEYS if k in base}, own, path, where, f"like: {target}")
        return {"name": name, **merged}

    return [resolve(m, ()) if isinstance(m, dict) else m for m in models]


def load_raw(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A config file as one mapping, not yet validated: its ``extends`` chain merged (each parent resolved
    first; a path relative to the extending file's folder), ``drop_models`` applied, ``like`` resolved."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: benchmark config not found")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from exc
    if not isinstance(raw, dict):
        raise UserError(f"{path}: top level must be a mapping")
    raw = dict(raw)
    parent_ref, drops = raw.pop("extends", None), raw.pop("drop_models", None)
    if parent_ref is None:
        if drops is not None:
            raise UserError(f"{path}: drop_models: only a config that extends another can drop models")
        merged = raw
    else:
        if not isinstance(parent_ref, str) or not parent_ref.strip():
            raise UserError(f"{path}: extends: expected the path of a benchmark YAML, got {parent_ref!r}")
        parent_path = path.parent / parent_ref
        chain = (*_chain, path.resolve())
        if parent_path.resolve() in chain:
            names = " -> ".join(p.name for p in (*chain, parent_path.resolve()))
            raise UserError(f"{path}: extends: cycle {names}")
        if not parent_path.is_file():
            raise UserError(f"{path}: extends: {parent_ref} not found ({parent_path}; relative to "
                            f"{path.parent})")
        merged = _merge_child(load_raw(parent_path, chain), raw, drops, str(path), str(parent_path))
    if "models" in merged:
        merged["models"] = resolve_likes(merged["models"], str(path))
    return merged


# ------------------------------------------------------------------------------------- validation
def _check_keys(section: dict[Any, Any], allowed: Collection[str], where: str,
                what: str | None = None) -> None:
    unknown = sorted(str(k) for k in section if k not in allowed)
    if unknown:
        raise unknown_key(where, unknown[0], allowed, what)


def init_parameters(cls: type) -> set[str] | None:
    """The keyword arguments ``cls(...)`` accepts, following ``**kwargs`` up the MRO as jsonargparse does
    (a subclass's ``**kwargs`` adds the next ``__init__``'s parameters); None when the chain stays open."""
    names: set[str] = set()
    seen = False
    for klass in cls.__mro__:
        if klass is object:
            return None if seen else names
        init = vars(klass).get("__init__")
        if init is None:
            continue
        try:
            params = list(inspect.signature(init).parameters.values())[1:]  # less self
        except (TypeError, ValueError):
            return None
        seen = True
        names |= {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            return names
    return None


def _check_init_args(section: dict[Any, Any], cls: type, where: str) -> None:
    allowed = init_parameters(cls)
    if allowed is not None:
        _check_keys(section, allowed, where, f"{cls.__module__}.{cls.__qualname__}")


def _check_precision(value: Any, where: str) -> None:
    """Old precision names (``"32"``, ``"bf16"``) are refused up front, with `resolve_precision`'s message."""
    if value is not None and value != AUTO:
        resolve_precision(value, where=where)


def check_trainer(section: dict[Any, Any], where: str) -> None:
    """Check a trainer section: keys against ``lightning.pytorch.Trainer``, ``max_steps``, ``precision``."""
    for key in TRAINER_RESERVED:
        if key in section:
            raise UserError(f"{where}: {key} is set by the benchmark for each run (under --out)")
    _check_init_args(section, Trainer, where)
    if "max_steps" in section:
        _positive_int(section["max_steps"], f"{where}.max_steps")
    _check_precision(section.get("precision"), f"{where}.precision")


def nav_keys() -> set[str]:
    """The keys a ``navigation:`` section accepts: `NavigationConfig.accepted_keys` (its fields and the
    rules' parameters) less the hidden fields, plus the benchmark's own."""
    return NavigationConfig.accepted_keys() - set(NAV_HIDDEN_FIELDS) | set(NAV_OWN_KEYS)


def _positive_int(value: Any, where: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise UserError(f"{where}: must be an integer >= {minimum}, got {value!r}")
    return value


def _bool(raw: dict[str, Any], key: str, default: bool, where: str) -> bool:
    value = raw.get(key, default)
    if not isinstance(value, bool):
        raise UserError(f"{where}: {key} must be true or false, got {value!r}")
    return value


def _mapping(value: Any, message: str) -> dict[Any, Any]:
    """A copy of ``value``, which must be a mapping (else ``message`` is the error)."""
    if not isinstance(value, dict):
        raise UserError(message)
    return dict(value)


def _checked(where: str, make: Callable[[], Any]) -> Any:
    """``make()``, with a UserError or TypeError it raises re-raised as one line prefixed by ``where`` (a
    message that names the section itself, ``frame.kind: ...`` under ``data.frame``, is named once)."""
    try:
        return make()
    except (UserError, TypeError) as exc:
        msg, last = str(exc), where.rsplit(".", 1)[-1]
        if msg.startswith(f"{last}.") or msg.startswith(f"{last}: "):
            raise UserError(f"{where}{msg[len(last):]}") from None
        raise UserError(f"{where}: {msg}") from None


def _fill(section: dict[str, Any], defaults: dict[str, Any]) -> None:
    """Set each absent key of ``section`` to its default (a tuple default as a list, as YAML writes it)."""
    for key, value in defaults.items():
        section.setdefault(key, list(value) if isinstance(value, tuple) else value)


def _int_list(value: Any, where: str) -> list[int]:
    if not isinstance(value, list) or not value or not all(isinstance(s, int) and not isinstance(s, bool)
                                                           for s in value):
        raise UserError(f"{where}: must be a non-empty list of integers, got {value!r}")
    return list(value)


def parse_data(section: Any, where: str) -> dict[str, Any]:
    """Validate one data section (``data`` or an entry of ``datasets``), its ``sim`` and ``procedural``
    overrides included, and fill its defaults (`GenerateConfig`'s, where that class receives the key)."""
    if section is not None and not isinstance(section, dict):
        raise UserError(f"{where}: must be a mapping")
    data = dict(section or {})
    _check_keys(data, DATA_KEYS, where)
    src = data.setdefault("source", "procedural")
    if src not in DATA_SOURCES:
        raise UserError(f"{where}.source must be one of {', '.join(DATA_SOURCES)}, got {src!r}")
    if src != "procedural" and not data.get(f"{src}_dir"):
        raise UserError(f"{where}.{src}_dir is required when data.source is {src}")
    if src == "r2v":
        data.setdefault("layouts", None)  # None: every accepted R2V plan (refused files are skipped)
    generate = GenerateConfig()
    _fill(data, {**{key: getattr(generate, key) for key in DATA_GENERATE_KEYS}, "workers": DATA_WORKERS})
    if data["layouts"] is not None:
        _positive_int(data["layouts"], f"{where}.layouts")
    elif any(isinstance(x, int) and not isinstance(x, bool) and x > 1 for x in data["splits"]):
        raise UserError(f"{where}.splits: layout counts {data['splits']} need a layouts count; with layouts: "
                        "null (every accepted plan) give fractions, e.g. [0.8, 0.1, 0.1]")
    _positive_int(data["workers"], f"{where}.workers")
    sim = _mapping(data.setdefault("sim", {}), f"{where}.sim must be a mapping of SimConfig fields")
    _check_keys(sim, {f.name for f in fields(SimConfig)}, f"{where}.sim")
    _checked(f"{where}.sim", lambda: SimConfig.from_dict({**SimConfig().to_dict(), **sim}))
    frame = _mapping(data.setdefault("frame", {}),
                     f"{where}.frame must be a mapping (kind: robot | centred, canvas: px)")
    data["frame"] = _checked(f"{where}.frame", lambda: FrameConfig.from_dict(frame).to_dict())
    procedural = _mapping(data.setdefault("procedural", {}), f"{where}.procedural must be a mapping of "
                          "ProceduralConfig fields (e.g. preset: corridor)")
    _check_keys(procedural, {f.name for f in fields(ProceduralConfig)}, f"{where}.procedural")
    if src == "procedural":
        _checked(f"{where}.procedural",
                 lambda: ProceduralConfig.from_dict({**asdict(ProceduralConfig()), **procedural}))
    return data


def _parse_model(m: Any, mw: str, datasets: Collection[str]) -> None:
    """Validate one model entry: its keys, its class_path (resolved now), its init_args against the class."""
    if not isinstance(m, dict):
        raise UserError(f"{mw}: must be a mapping with at least 'class_path'")
    if "class" in m:
        raise UserError(f"{mw}: 'class' is now 'class_path' (the LightningCLI key, as in `fit --config`); "
                        "rename it")
    if "class_path" not in m:
        raise UserError(f"{mw}: needs class_path (a built-in class name or a dotted path) or like: NAME")
    _check_keys(m, MODEL_KEYS, mw)
    cls = resolve_predictor_class(m["class_path"], f"{mw}: class_path")
    modes = m.get("supervision")
    for mode in [] if modes is None else (modes if isinstance(modes, list) else [modes]):
        if mode not in SUPERVISION_MODES:
            raise UserError(f"{mw}: supervision {mode!r} is not one of {', '.join(SUPERVISION_MODES)}")
    if m.get("init_args") is not None:
        init = _mapping(m["init_args"], f"{mw}: init_args must be a mapping")
        _check_init_args(init, cls, f"{mw}: init_args")
    if m.get("seeds") is not None:
        _int_list(m["seeds"], f"{mw}: seeds")
    _bool(m, "train", True, mw)
    if m.get("trainer") is not None:
        check_trainer(_mapping(m["trainer"], f"{mw}: trainer must be a mapping of Trainer arguments "
                               "(overrides of the trainer section)"), f"{mw}: trainer")
    if m.get("train_data", MAIN_DATA) not in datasets:
        raise UserError(f"{mw}: train_data {m['train_data']!r} is not a dataset ({', '.join(datasets)})")


def parse_navigation(section: Any, where: str) -> dict[str, Any]:
    """Validate the navigation section and fill the defaults the runner reads (`NavigationConfig`'s own)."""
    if section is not None and not isinstance(section, dict):
        raise UserError(f"{where}: must be a mapping")
    nav = dict(section or {})
    _check_keys(nav, nav_keys(), where)
    if not nav:
        return nav
    defaults = NavigationConfig()
    _fill(nav, {**{key: getattr(defaults, key) for key in NAV_JOB_KEYS}, "split": "test", "predictors": [],
                "pq_sources": ["target"]})
    _positive_int(nav["episodes"], f"{where}.episodes")
    if not isinstance(nav["pq_sources"], list) or not set(nav["pq_sources"]) <= set(NAV_PQ_SOURCES) \
            or not nav["pq_sources"]:
        raise UserError(f"{where}.pq_sources must be a non-empty list of target/global/truth, "
                        f"got {nav['pq_sources']!r}")
    _check_precision(nav.get("precision"), f"{where}.precision")
    NavigationConfig.from_dict({k: nav[k] for k in nav if k not in NAV_OWN_KEYS}, where)
    return nav


def parse_config(raw: Any, where: str = "config") -> BenchmarkConfig:
    """Validate a loaded YAML mapping (every section, against what it configures) and fill defaults."""
    if not isinstance(raw, dict):
        raise UserError(f"{where}: top level must be a mapping")
    for key in INHERIT_KEYS:
        if key in raw:
            raise UserError(f"{where}: {key}: resolved when a config file is read; not allowed here "
                            "(e.g. in --set)")
    _check_keys(raw, TOP_KEYS, where)
    data = parse_data(raw.get("data"), f"{where}: data")
    datasets_raw = _mapping(raw.get("datasets") if raw.get("datasets") is not None else {},
                            f"{where}: datasets must be a mapping of name -> data section")
    datasets = {}
    for dname, section in datasets_raw.items():
        if not isinstance(dname, str) or dname == MAIN_DATA:
            raise UserError(f"{where}: datasets: {dname!r} is not a usable name ({MAIN_DATA!r} is the data "
                            "section)")
        datasets[dname] = parse_data(section, f"{where}: datasets.{dname}")
    cross_test = _bool(raw, "cross_test", False, where)
    test = _bool(raw, "test", True, where)
    nav_raw = raw.get("navigation")
    if not test and isinstance(nav_raw, dict) and nav_raw and nav_raw.get("split") != "val":
        raise UserError(f"{where}: test: false (a selection run) reads no test split: set "
                        "navigation.split: val (or navigation: null)")
    dm = _mapping(raw.get("datamodule") or {},
                  f"{where}: datamodule must be a mapping of ExplorationDataModule arguments")
    for key, why in DATAMODULE_RESERVED.items():
        if key in dm:
            raise UserError(f"{where}: datamodule.{key} is set by the benchmark ({why})")
    _check_init_args(dm, ExplorationDataModule, f"{where}: datamodule")
    trainer = _mapping(raw.get("trainer") or {}, f"{where}: trainer must be a mapping of Trainer arguments")
    check_trainer(trainer, f"{where}: trainer")
    seeds = _int_list(raw.get("seeds", [0]), f"{where}: seeds")
    models = resolve_likes(raw.get("models"), where)
    if not isinstance(models, list) or not models:
        raise UserError(f"{where}: models must be a non-empty list")
    names = set()
    for i, m in enumerate(models):
        mw = f"{where}: models[{i}]"
        _parse_model(m, mw, [MAIN_DATA, *datasets])
        name = entry_name(m)
        if name in names:
            raise UserError(f"{mw}: duplicate model name {name!r}")
        names.add(name)
    nav = parse_navigation(raw.get("navigation"), f"{where}: navigation")
    overrides = raw.get("overrides") or []
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise UserError(f"{where}: overrides must be a list of KEY=VALUE strings (a record of --set), "
                        f"got {overrides!r}")
    figs = _mapping(raw.get("figures") or {}, f"{where}: figures must be a mapping")
    _check_keys(figs, FIG_KEYS, f"{where}: figures")
    _fill(figs, {"enabled": True, "samples": inspect.signature(write_figures).parameters["samples"].default})
    _positive_int(figs["samples"], f"{where}: figures.samples")
    cfg = BenchmarkConfig(name=str(raw.get("name", "benchmark")), data=data, datamodule=dm, trainer=trainer,
                          seeds=seeds, models=copy.deepcopy(models), navigation=nav, figures=figs,
                          datasets=datasets, cross_test=cross_test, test=test, overrides=list(overrides))
    known = {r.name for r in cfg.runs()}
    for p in nav.get("predictors", []):
        if p not in known:
            raise UserError(f"{where}: navigation.predictors names {p!r}, not a model run "
                            f"({', '.join(sorted(known))})")
    return cfg


def load_config(path: str | Path, overrides: Sequence[str] = ()) -> BenchmarkConfig:
    """Read a benchmark YAML file (its ``extends`` chain resolved), apply ``--set KEY=VALUE`` overrides to
    the result, and validate it. The overrides are recorded (``overrides:`` of the resolved config)."""
    path = Path(path)
    raw = load_raw(path)
    if overrides:
        raw = apply_overrides(raw, overrides)
        recorded = raw.get("overrides") or []
        raw["overrides"] = recorded + list(overrides) if isinstance(recorded, list) else recorded
    cfg = parse_config(raw, where=str(path))
    cfg.source_path = str(path)
    return cfg


def check_data_paths(cfg: BenchmarkConfig) -> None:
    """Refuse, before any work starts, a config whose R2V folder does not exist (naming key, path and fix).

    Paths resolve against the current working directory, like ``--out``. Kept out of `parse_config`
    so that configs can be validated on a machine without the data.
    """
    where = cfg.source_path or "config"
    for name, d in cfg.all_data().items():
        if d["source"] != "r2v":
            continue
        key = "data.r2v_dir" if name == MAIN_DATA else f"datasets.{name}.r2v_dir"
        folder = Path(d["r2v_dir"])
        if not folder.is_dir():
            raise UserError(f"{where}: {key} {folder} is not a folder (paths resolve against the working "
                            f"directory); get the R2V plans with: semsight-bench download r2v --out {folder}")
