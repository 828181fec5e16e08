"""Training speed by torch thread count, alone and beside a busy neighbour: `python benchmarks/bench_threads.py`.

Trains the profile (default ``tornado``) for ``--steps`` env steps through ``tornado train``'s own code, once per
setting, in temporary folders, with no evaluation inside the run: ``train.torch_threads`` 1 and 2, each on an
otherwise idle machine and beside a neighbour process that keeps one core busy (a pure-Python loop, as another
training, a test run or a browser would). ``--repeats`` runs of each give a median. Prints env-steps/s per
setting and the ratios that decide the thread count: two threads against one, alone and beside the neighbour.

Why it matters: torch's CPU kernels run on OpenMP threads that spin while they wait for each other. On a 2-core
machine with one core taken, a second torch thread waits for a core at every gradient step.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import tempfile
import time
from pathlib import Path

from tornadodrone.policy import train as train_mod
from tornadodrone.profiles import load_profile, resolve_profile


def _spin(stop) -> None:  # noqa: ANN001 - a multiprocessing Event
    while not stop.is_set():
        for _ in range(100_000):
            pass


def run_once(profile, steps: int, threads: int) -> float:  # noqa: ANN001
    """Env steps per second of one short training at ``threads`` torch threads (learning from step 1000)."""
    tc = profile.train.model_copy(update={"steps": steps, "torch_threads": threads, "eval_every_steps": 10 * steps,
                                          "final_eval_episodes": 0, "learning_starts": min(1000, steps // 4),
                                          "checkpoint_every_s": 1e6})  # fmt: skip
    prof = profile.model_copy(update={"train": tc})
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = train_mod.train(prof, Path(tmp) / "run")
        return result.steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=30_000, help="env steps per run (default 30000)")
    ap.add_argument("--profile", default="tornado", help="training profile (default: tornado)")
    ap.add_argument("--repeats", type=int, default=2, help="runs per setting, for the median (default 2)")
    args = ap.parse_args()
    profile = load_profile(resolve_profile(args.profile, "train"))
    rates: dict[tuple[int, bool], float] = {}
    for busy in (False, True):
        stop = mp.Event()
        neighbour = mp.Process(target=_spin, args=(stop,), daemon=True) if busy else None
        if neighbour is not None:
            neighbour.start()
        try:
            for threads in (1, 2):
                runs = [run_once(profile, args.steps, threads) for _ in range(args.repeats)]
                rates[threads, busy] = statistics.median(runs)
                where = "beside a busy neighbour" if busy else "alone"
                print(f"{profile.name}: {threads} torch thread(s), {where}: "
                      f"{rates[threads, busy]:.0f} env-steps/s (median of {args.repeats}: "
                      f"{', '.join(f'{r:.0f}' for r in runs)})", flush=True)  # fmt: skip
        finally:
            stop.set()
            if neighbour is not None:
                neighbour.join()
    print(f"\n2 threads / 1 thread: alone x{rates[2, False] / rates[1, False]:.2f}, "
          f"beside a busy neighbour x{rates[2, True] / rates[1, True]:.2f}")  # fmt: skip
    print(f"1 thread beside a neighbour / alone: x{rates[1, True] / rates[1, False]:.2f}; "
          f"2 threads: x{rates[2, True] / rates[2, False]:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
