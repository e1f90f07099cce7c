"""argparse flags from option dataclasses (the fields' metadata: flag, metavar, help, and optionally
``choices``, ``type``, ``boolean_optional`` and ``preset_key``, whose values per preset the help shows)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any, Mapping

from . import CLIError

__all__ = ["add_options", "nonneg_int", "options_from_args"]


def nonneg_int(text: str) -> int:
    """argparse ``type`` of a count or seed: an integer >= 0 (argparse names the flag in its error)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return v


def _shown(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def add_options(group: Any, cls: type, defaults: Mapping[str, Any] | None = None) -> None:
    """One flag per field of the dataclass ``cls`` (dest = the field's name, default = its default or
    ``defaults[name]``)."""
    over = dict(defaults or {})
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if "flag" not in meta:
            continue
        default = over.get(f.name, f.default)
        key = meta.get("preset_key")
        if key is not None and default is None:
            from ..pipeline import PRESETS

            vals = {name: p[key] for name, p in PRESETS.items() if key in p}
            if len(set(map(str, vals.values()))) == 1:
                shown = f" (default {_shown(next(iter(vals.values())))})"
            else:
                shown = " (" + "; ".join(f"{n}: {_shown(v)}" for n, v in vals.items()) + ")"
        else:
            shown = "" if default is None else f" (default {_shown(default)})"
        kw: dict[str, Any] = {"dest": f.name, "default": default, "help": meta["help"] + shown}
        if meta.get("boolean_optional"):
            kw["action"] = argparse.BooleanOptionalAction
        else:
            if meta.get("metavar"):
                kw["metavar"] = meta["metavar"]
            if meta.get("choices"):
                kw["choices"] = meta["choices"]
            if "type" in meta:
                kw["type"] = meta["type"]
            elif f.default is None:
                kw["type"] = {"float": float, "int": int}.get(str(f.type).split("|")[0].strip(), str)
            else:
                kw["type"] = type(f.default)
        group.add_argument(meta["flag"], **kw)


def options_from_args(cls: Any, args: argparse.Namespace) -> Any:
    """``cls.from_namespace(args)``; a bad value is a CLIError naming its flag."""
    try:
        return cls.from_namespace(args)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
