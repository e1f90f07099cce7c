"""Layering: L0-L2 modules import no heavy adapter dependency (DESIGN.md)."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import hybridfocus

HEAVY = ("cv2", "onnxruntime", "rospy", "rclpy", "rerun", "dask", "imageio_ffmpeg", "tqdm", "skimage", "onnx")
L3_PACKAGES = ("io", "viz", "detect", "ros", "cli", "batch")


def _core_modules() -> list[str]:
    names = []
    for info in pkgutil.walk_packages(hybridfocus.__path__, prefix="hybridfocus."):
        parts = info.name.split(".")
        if parts[1] in L3_PACKAGES or parts[1] == "__main__":
            continue
        names.append(info.name)
    return names


def test_core_modules_exist():
    mods = _core_modules()
    assert "hybridfocus.types" in mods
    assert "hybridfocus.topics" in mods


def test_core_layers_import_no_heavy_dependency():
    mods = _core_modules()
    code = (
        "import sys, importlib\n"
        f"for m in {mods!r}: importlib.import_module(m)\n"
        f"bad = sorted(h for h in {HEAVY!r} if h in sys.modules)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"L0-L2 modules imported heavy dependencies: {out.stdout.strip()}"
