from __future__ import annotations

import os

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.dirname(__file__)), ".numba_cache"))

from hypothesis import settings  # noqa: E402

# the same examples on every run (CI and here): a property test that passes once passes again;
# HYPOTHESIS_PROFILE=explore searches afresh (and longer) when hunting for bugs
settings.register_profile("hybridfocus", derandomize=True)
settings.register_profile("explore", max_examples=400)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "hybridfocus"))
