"""argparse flags from option dataclasses (the fields' metadata: flag, metavar, help)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from . import CLIError

__all__ = ["add_options", "options_from_args"]


def add_options(group: Any, cls: type) -> None:
    """One flag per field of the dataclass ``cls`` (dest = the field's name, default = its default)."""
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if "flag" not in meta:
            continue
        kind = {"float": float, "int": int}.get(str(f.type).split("|")[0].strip(), str) if f.default is None else type(f.default)
        shown = "" if f.default is None else f" (default {f.default:g})" if isinstance(f.default, float) else f" (default {f.default})"
        group.add_argument(meta["flag"], dest=f.name, type=kind, default=f.default, metavar=meta.get("metavar"),
                           help=meta["help"] + shown)


def options_from_args(cls: Any, args: argparse.Namespace) -> Any:
    """``cls.from_namespace(args)``; a bad value is a CLIError naming its flag."""
    try:
        return cls.from_namespace(args)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
