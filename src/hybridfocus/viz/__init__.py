"""Visualisation (L3): overlays drawn with OpenCV (imported lazily)."""

from __future__ import annotations

from .overlay import FOCUS_COLOURS, annotate, apply_colormap, score_map_rgb, draw_box, draw_cells, draw_detections, draw_focus, draw_heatmap, draw_text, render_step

__all__ = ["FOCUS_COLOURS", "annotate", "apply_colormap", "draw_box", "draw_cells", "draw_detections", "draw_focus", "draw_heatmap", "draw_text", "render_step", "score_map_rgb"]
