import numpy as np
import pytest

from tornadodrone.env.world import World
from tornadodrone.profiles import EnvConfig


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
