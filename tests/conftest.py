from pathlib import Path

import numpy as np
import pytest

from tornadodrone.env.world import World
from tornadodrone.profiles import EnvConfig

# The first bundled agent (DSL PID, offset actions of 0.25 m): tests that pin numbers an
# offset-mode actor produces use it, so that retraining the bundled agent does not move them.
V1_POLICY = Path(__file__).parent / "data" / "tornado-v1.safetensors"

# A Ray sweep's or shard's deadline, only there so a hung Ray cannot hang the suite. Tune on a starved
# machine is slow: the optuna case took 38 s alone and 512 s next to two CPU-bound loops (600 s ran
# out once when a CI run shared the machine with three trainings).
RAY_DEADLINE_S = 1800


def place(world: World, pos, pad_pos=(2.0, 2.0, 0.5), vel=(0.0, 0.0, 0.0)) -> World:
    """Put every drone at ``pos`` (level, still) and its pad at ``pad_pos`` (static)."""
    world.pos[:] = pos
    world.vel[:] = vel
    world.omega[:] = 0.0
    world.quat[:] = [0, 0, 0, 1]
    world.pad.pos[:] = pad_pos
    world.pad.vel[:] = 0.0
    world.pad.motion[:] = 0
    if hasattr(world, "_sync_bodies"):
        world._sync_bodies()
    return world


@pytest.fixture
def cfg() -> EnvConfig:
    return EnvConfig()


@pytest.fixture
def seeds():
    return lambda *s: np.array(s, dtype=np.uint64)
