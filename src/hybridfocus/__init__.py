"""hybridfocus: curiosity for robots.

Bottom-up novelty from an online spatiotemporal topic model (ROST semantics), top-down
focus from an object detector, a hybrid focus that merges both, and semantic mapping.
"""

from __future__ import annotations

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["__version__"]
