"""World and VecEnv throughput: `python benchmarks/bench_world.py [--quick]`."""

from __future__ import annotations

import sys

from tornadodrone.bench import run_all

if __name__ == "__main__":
    for r in run_all(quick="--quick" in sys.argv):
        rate = f"{r.rate:>12.2f}" if r.unit.startswith("ratio") else f"{r.rate:>12,.0f}"
        print(f"{r.name:22s} N={r.n:<5d} {rate} {r.unit}")
