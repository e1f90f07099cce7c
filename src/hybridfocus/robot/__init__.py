"""The robot loop (L2): camera frames, scans and poses -> focus, semantic map and goals."""

from .loop import GOAL_DECISIONS, LoopResult, RobotLoop
from .sync import PoseTrack, ScanTrack, compose, interpolate, inverse

__all__ = ["RobotLoop", "LoopResult", "GOAL_DECISIONS", "PoseTrack", "ScanTrack", "compose", "inverse", "interpolate"]
