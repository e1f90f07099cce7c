from __future__ import annotations

import os

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.dirname(__file__)), ".numba_cache"))

from hypothesis import settings  # noqa: E402

# the same examples on every run (CI and here): a property test that passes once passes again;
# HYPOTHESIS_PROFILE=explore searches afresh (and longer) when hunting for bugs
settings.register_profile("hybridfocus", derandomize=True)
settings.register_profile("explore", max_examples=400)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "hybridfocus"))


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def turtlebot_bag(tmp_path_factory):
    """``hybridfocus sim turtlebot --detector --bag`` on 200 frames: DIR/tb.bag and the
    simulator's own outputs in DIR/sim (shared by the replay and the rosbag play tests)."""
    from hybridfocus.cli import main

    d = tmp_path_factory.mktemp("tb")
    assert main(["sim", "turtlebot", "--out", str(d / "sim"), "--detector", "--bag", str(d / "tb.bag"), "--max-frames", "200"]) == 0
    return d
