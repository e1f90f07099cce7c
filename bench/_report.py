"""Shared by the bench scripts: the machine record and the JSON output."""

from __future__ import annotations

import json
import os
import platform
from typing import Any


def machine_info(**extra: Any) -> dict[str, Any]:
    """Python version, CPU count, load average and numba threads, plus ``extra`` fields."""
    return {
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "numba_threads": os.environ.get("NUMBA_NUM_THREADS"),
        **extra,
    }


def emit(report: dict[str, Any], out: str | None) -> dict[str, Any]:
    """Print ``report`` as indented JSON and, when ``out`` is given, write it there too."""
    text = json.dumps(report, indent=2)
    print(text)
    if out:
        with open(out, "w") as fh:
            fh.write(text + "\n")
    return report
