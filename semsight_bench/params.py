"""Config fields that describe themselves: default, help and constraints in one `dataclasses.field`;
and `build`, the one way a config dataclass is made from a mapping (unknown keys refused by name).

A navigation parameter is declared once, as a dataclass field made by `param` (default, help text,
bounds, choices, a custom check). Everything else reads that declaration: `validate_fields` (the one
validator), `coerce_fields` (YAML/CLI input to the field's type), `build` (a mapping to the
dataclass, unknown keys refused) and `add_flag` (the ``--kebab-case`` command-line flag). So adding
a parameter is adding a field and the code that uses it.

Metadata keys (all optional): ``help``; ``ge``/``gt``/``le``/``lt`` (numeric bounds); ``choices``
(allowed strings, or allowed items of a tuple; also the flag's choices); ``check(value, option)``
(raises `UserError`; when given, it replaces the ``choices`` test);
``parse(text)`` (how a string becomes the value, e.g. a comma-separated list); ``flag`` (the option
name, when it is not ``--`` + the field name in kebab case); ``metavar``.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Callable, Collection, Mapping
from functools import cache
from typing import Any

from semsight_bench.errors import UserError

_MISSING = dataclasses.MISSING


def param(default: Any = _MISSING, help: str = "", *, default_factory: Callable[[], Any] | None = None,
          ge: float | None = None, gt: float | None = None, le: float | None = None, lt: float | None = None,
          choices: tuple[str, ...] | None = None, check: Callable[[Any, str], Any] | None = None,
          parse: Callable[[str], Any] | None = None, flag: str | None = None,
          metavar: str | None = None) -> Any:
    """A dataclass field whose metadata holds its help text and constraints (see the module docstring)."""
    meta = {"help": help, "ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices, "check": check,
            "parse": parse, "flag": flag, "metavar": metavar}
    meta = {k: v for k, v in meta.items() if v is not None}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@cache
def field_types(cls: type) -> dict[str, Any]:
    """Field name -> resolved type annotation (string annotations evaluated once per class)."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def unwrap(tp: Any) -> tuple[Any, bool]:
    """``X | None`` -> (X, True); another type -> (its origin, e.g. ``tuple[str, ...]`` -> tuple, False)."""
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        base, _ = unwrap(rest[0]) if len(rest) == 1 else (object, False)
        return base, type(None) in args
    return typing.get_origin(tp) or tp, False


def option(f: dataclasses.Field) -> str:
    """The field's command-line option: metadata ``flag`` or ``--`` + the name in kebab case."""
    return f.metadata.get("flag") or "--" + f.name.replace("_", "-")


def default_of(f: dataclasses.Field) -> Any:
    """The field's default (calling its factory)."""
    if f.default_factory is not _MISSING:
        return f.default_factory()
    return None if f.default is _MISSING else f.default


def coerce(f: dataclasses.Field, tp: Any, value: Any) -> Any:
    """Input (YAML, CLI, Python) to the field's type where that is lossless: a string through the field's
    ``parse`` (tuples: comma-separated), int -> float for float fields, list -> tuple for tuple fields."""
    base, _ = unwrap(tp)
    parse = f.metadata.get("parse")
    if isinstance(value, str) and parse is not None:
        value = parse(value)
    elif isinstance(value, str) and base is tuple:
        value = [v.strip() for v in value.split(",") if v.strip()]
    if base is tuple and isinstance(value, list):
        return tuple(value)
    if base is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def coerce_fields(obj: Any) -> None:
    """`coerce` every field of a (frozen) dataclass instance in place; call from ``__post_init__``."""
    types_ = field_types(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        new = coerce(f, types_[f.name], value)
        if new is not value:
            object.__setattr__(obj, f.name, new)


def _bounds_text(meta: Mapping[str, Any]) -> str:
    low = ("[", meta["ge"]) if "ge" in meta else ("(", meta["gt"]) if "gt" in meta else None
    high = ("]", meta["le"]) if "le" in meta else (")", meta["lt"]) if "lt" in meta else None
    if low and high:
        return f" in {low[0]}{low[1]:g}, {high[1]:g}{high[0]}"
    if low:
        return f" {'>=' if low[0] == '[' else '>'} {low[1]:g}"
    if high:
        return f" {'<=' if high[0] == ']' else '<'} {high[1]:g}"
    return ""


def _in_bounds(value: float, meta: Mapping[str, Any]) -> bool:
    return not (("ge" in meta and value < meta["ge"]) or ("gt" in meta and value <= meta["gt"])
                or ("le" in meta and value > meta["le"]) or ("lt" in meta and value >= meta["lt"]))


def check_field(f: dataclasses.Field, tp: Any, value: Any) -> None:
    """Validate one value against the field's type and metadata; `UserError` naming the option."""
    meta, opt = f.metadata, option(f)
    base, optional = unwrap(tp)
    if value is None:
        if optional:
            return
        raise UserError(f"{opt}: must be given, got None")
    numeric = {int: "an integer", float: "a number"}.get(base)
    if numeric is not None:
        ok = not isinstance(value, bool) and isinstance(value, int if base is int else (int, float))
        ok = ok and not (isinstance(value, float) and not math.isfinite(value)) and _in_bounds(value, meta)
        if not ok:
            raise UserError(f"{opt}: must be {numeric}{_bounds_text(meta)}, got {value!r}")
    elif base is bool and not isinstance(value, bool):
        raise UserError(f"{opt}: must be true or false, got {value!r}")
    elif base is str and not isinstance(value, str):
        raise UserError(f"{opt}: must be a string, got {value!r}")
    elif base is tuple and not (isinstance(value, tuple) and all(isinstance(v, str) for v in value)):
        raise UserError(f"{opt}: must be a list of strings, got {value!r}")
    choices = meta.get("choices")
    if "check" in meta:  # a field's own check replaces the choices test
        meta["check"](value, opt)
    elif choices is not None and base in (str, tuple):
        for item in (value if base is tuple else (value,)):
            if item not in choices:
                raise UserError(f"{opt}: expected one of {', '.join(choices)}, got {item!r}")


def validate_fields(obj: Any) -> None:
    """Validate every field of a dataclass instance by its metadata."""
    types_ = field_types(type(obj))
    for f in dataclasses.fields(obj):
        check_field(f, types_[f.name], getattr(obj, f.name))


def field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def unknown_key(where: str, key: Any, allowed: Collection[str], what: str | None = None) -> UserError:
    """The one-line error of an unknown key: its path, and the closest known key (or what is known)."""
    close = difflib.get_close_matches(str(key), sorted(allowed), n=1)
    if close:
        hint = f"; did you mean {close[0]!r}?"
    elif what and len(allowed) > 20:
        hint = f"; see the parameters of {what}"
    else:
        hint = f"; known: {', '.join(sorted(allowed))}"
    return UserError(f"{where}: unknown key {str(key)!r}{hint}")


def build(cls: type, data: Mapping[str, Any], where: str) -> Any:
    """``cls(**data)`` with an unknown key refused (`unknown_key`, naming ``where``); values are coerced by
    the class's ``__post_init__`` where it has one (`coerce_fields`)."""
    if not isinstance(data, Mapping):
        raise UserError(f"{where}: expected a mapping, got {type(data).__name__}")
    known = field_names(cls)
    unknown = sorted(str(k) for k in data if k not in known)
    if unknown:
        raise unknown_key(where, unknown[0], known)
    return cls(**data)


def default_text(value: Any) -> str:
    """A default as the help shows it."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return ",".join(map(str, value))
    return "none" if value is None else str(getattr(value, "name", value))


def add_flag(parser: argparse._ActionsContainer, f: dataclasses.Field, tp: Any, dest: str,
             prefix: str = "", default: str | None = None) -> argparse.Action:
    """Add the field's flag: type from the annotation, help and choices from the metadata, default None
    (so a flag left out is told apart from one given; the default stays the dataclass's).

    ``prefix`` starts the help (e.g. the rule a flag belongs to); ``default`` replaces the shown default.
    """
    meta = f.metadata
    base, _ = unwrap(tp)
    shown = default if default is not None else default_text(default_of(f))
    text = f"{prefix}{meta.get('help', '')} (default {shown})".replace("%", "%%")
    kwargs: dict[str, Any] = {"dest": dest, "default": None, "help": text}
    if base is bool:
        kwargs["action"] = argparse.BooleanOptionalAction
    else:
        kwargs["type"] = base if base in (int, float) else str
        if meta.get("choices") is not None and base is not tuple:
            kwargs["choices"] = meta["choices"]
        else:
            kwargs["metavar"] = meta.get("metavar") or f.name.upper()
    return parser.add_argument(option(f), **kwargs)
