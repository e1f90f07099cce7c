"""Focus of attention (L1): the perplexity interpreter (bottom-up focus) and selectors, the
top-down focus (detections -> objects of interest), and the hybrid focus (the most curious
region that is not a known object, held steady with the ego-motion).

The top-down functions live in :mod:`hybridfocus.focus.top_down`; ego-motion (camera models,
trajectories, phase correlation) in :mod:`hybridfocus.egomotion` (re-exported here).
"""

from __future__ import annotations

from ..egomotion import (
    DownwardCamera,
    EgoMotionSource,
    ForwardCamera,
    ImageMotion,
    NoMotion,
    OdometryMotion,
    PhaseCorrelationMotion,
    PoseTrajectory,
    ShiftTrajectory,
    relative_pose,
)
from .baselines import ColourRarity, RandomFocus, SpectralResidualSaliency, spectral_residual
from .evaluation import auroc, focus_hit
from .hybrid import DECISIONS, HybridDecision, HybridFocus, group_coverage, known_coverage
from .interpreter import (
    GROUP_SCORINGS,
    ArgmaxSelector,
    FocusGroup,
    Interpretation,
    PerplexityInterpreter,
    argmax_focus,
    cell_areas_px,
    label_4connected,
)
from .novelty import NoveltyInterpreter, score_of_map

__all__ = [
    "auroc",
    "focus_hit",
    "ColourRarity",
    "RandomFocus",
    "SpectralResidualSaliency",
    "spectral_residual",
    "GROUP_SCORINGS",
    "ArgmaxSelector",
    "FocusGroup",
    "Interpretation",
    "PerplexityInterpreter",
    "NoveltyInterpreter",
    "score_of_map",
    "argmax_focus",
    "cell_areas_px",
    "label_4connected",
    "DECISIONS",
    "HybridDecision",
    "HybridFocus",
    "group_coverage",
    "known_coverage",
    "DownwardCamera",
    "EgoMotionSource",
    "ForwardCamera",
    "ImageMotion",
    "NoMotion",
    "OdometryMotion",
    "PhaseCorrelationMotion",
    "PoseTrajectory",
    "ShiftTrajectory",
    "relative_pose",
]

# top-down focus (issue 5) exports go below this line.
