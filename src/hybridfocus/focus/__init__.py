"""Focus of attention (L1): the perplexity interpreter (bottom-up focus) and selectors.

``top_down`` (detections -> focus) is exported here too once it lands.
"""

from __future__ import annotations

from .baselines import ColourRarity, RandomFocus, SpectralResidualSaliency, spectral_residual
from .evaluation import auroc, focus_hit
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
    "argmax_focus",
    "cell_areas_px",
    "label_4connected",
]

# top-down focus (issue 5) exports go below this line.
