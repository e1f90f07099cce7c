"""Online spatiotemporal topic models (ROST semantics, numba kernels)."""

from .model import NEIGHBOURHOODS, NotFittedError, SpatioTemporalTopicModel

__all__ = ["SpatioTemporalTopicModel", "NotFittedError", "NEIGHBOURHOODS"]
