"""Actor inference latency: `python benchmarks/bench_inference.py [POLICY]` (median of many calls).

Without POLICY it times randomly initialised actors of the bundled (256-256) and the paper's
(512-512-256-128) shapes, so the figure exists before any training.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from tornadodrone.policy import MlpActor
from tornadodrone.policy.actor import random_actor


def median_us(actor: MlpActor, batch: int, calls: int) -> float:
    obs = np.random.default_rng(0).uniform(-1, 1, (batch, actor.obs_dim)).astype(np.float32)
    x = obs[0] if batch == 1 else obs
    for _ in range(100):
        actor.act(x)
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        actor.act(x)
        times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times)


if __name__ == "__main__":
    actors = {sys.argv[1]: MlpActor.load(sys.argv[1])} if len(sys.argv) > 1 else {
        "random 256-256": random_actor((256, 256)), "random 512-512-256-128": random_actor((512, 512, 256, 128))}
    for name, actor in actors.items():
        one = median_us(actor, 1, 5000)
        batch = median_us(actor, 1024, 200)
        print(f"{name}: one observation {one:.1f} us median; batch of 1024 {batch:.0f} us ({batch / 1024:.2f} us/obs)")
