"""Tune the baseline's crazyflie-pid constants on a tuning seed, the way the scenarios' values were chosen.

Usage: python tools/tune_baseline.py [--seed 7] [--episodes 300] [--passes 2] [--out runs/tune-baseline]

Coordinate search from the scenarios' current ``baseline.crazyflie_pid``: for one constant at a
time, every candidate value below is flown with the others held, and the best kept; then the next
constant, for ``--passes`` rounds over all of them. A setting beats the one held if it lands more
of the tuning scenarios' episodes (static, linear, curved and complex pads and the chase, no
wind) by more than ``--tolerance`` episodes, or about as many (within it) and closer: the mean
touchdown offset over the landings. (At 99.9 % success over 1500 episodes one landing more or less
is the draw's noise, about 1.2 episodes, not the constants'.) The tuning seed is none of the
published tables' (101 for training runs, 201-203 for the README and docs tables).

Writes ``OUT/trials.csv`` (every setting flown, with its landings and offset per scenario) and
prints the chosen constants as the YAML to put under ``baseline.crazyflie_pid`` in every scenario.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import yaml

from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import Profile, load_profile, resolve_scenarios

TUNING_SCENARIOS = ("spl", "lmpl", "cmpl", "ctl", "chase")
# Candidate values per constant (the current value is always among those flown).
CANDIDATES: dict[str, list[float | None]] = {
    "lookahead_s": [0.45, 0.5, 0.55, 0.6, 0.65],
    "descend_radius_m": [0.06, 0.08, 0.1, 0.12, 0.15],
    "descend_lookahead_s": [0.0, 0.05, 0.1, 0.2],
    "descend_step_m": [0.1, 0.15, 0.2, 0.25],
    "final_push_m": [0.05, 0.1, 0.2, 0.3],
    "max_step_speed_s": [0.4, 0.6, 0.8, 1.0],
    "settle_speed_mps": [None, 0.1, 0.2, 0.3, 0.5],
}

Setting = dict[str, float | None]
Score = tuple[int, float]  # (landings, mean touchdown offset [cm])


def beats(trial: Score, held: Score, tolerance: int) -> bool:
    """More landings by more than ``tolerance``, or as many within it and a smaller offset."""
    more = trial[0] - held[0]
    return more > tolerance or (abs(more) <= tolerance and trial[1] < held[1])


def setting_key(setting: Setting) -> tuple:
    """A setting as a hashable key, the same whatever order its constants were given in."""
    return tuple(sorted(setting.items(), key=lambda kv: kv[0]))


def coordinate_search(score: Callable[[Setting], Score], start: Setting, candidates: dict[str, list],
                      passes: int, tolerance: int = 0) -> tuple[Setting, dict[tuple, Score]]:  # fmt: skip
    """The best setting found by changing one constant at a time, and every setting scored on the way.

    ``score`` is called once per distinct setting; a constant moves only when a value
    :func:`beats` the setting held.
    """
    seen: dict[tuple, Score] = {}

    def scored(setting: Setting) -> Score:
        key = setting_key(setting)
        if key not in seen:
            seen[key] = score(setting)
        return seen[key]

    best = dict(start)
    for _ in range(passes):
        moved = False
        for name, values in candidates.items():
            for value in values:
                trial = {**best, name: value}
                if beats(scored(trial), scored(best), tolerance):
                    best, moved = trial, True
        if not moved:
            break
    return best, seen


def _profiles() -> list[Profile]:
    return [load_profile(resolve_scenarios(name)[0]) for name in TUNING_SCENARIOS]


def _fly(profiles: list[Profile], setting: Setting, episodes: int, seed: int) -> list[dict]:
    rows = []
    for prof in profiles:
        cfg = prof.baseline.model_copy(update=setting)
        res = run_scenario(prof, lambda n, dt, c=cfg: EkfPidBaseline(n, dt, c), episodes, seed)
        landed = res.episodes[res.episodes["outcome"] == "success"]
        rows.append({"scenario": res.name, "landed": len(landed),
                     "offset_cm": float(landed["touchdown_offset_cm"].mean())})  # fmt: skip
    return rows


def total(rows: list[dict]) -> Score:
    """Landings over the scenarios, and the mean offset over those landings (a scenario with none adds none)."""
    landed = sum(r["landed"] for r in rows)
    offset = sum(r["offset_cm"] * r["landed"] for r in rows if r["landed"]) / max(landed, 1)
    return landed, offset


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7, help="tuning seed (not a published table's)")
    ap.add_argument("--episodes", type=int, default=300, help="episodes per scenario and setting")
    ap.add_argument("--passes", type=int, default=2, help="rounds over all constants")
    ap.add_argument("--tolerance", type=int, default=2, help="landings within this many count as as many")
    ap.add_argument("--out", type=Path, default=Path("runs/tune-baseline"))
    args = ap.parse_args(argv)
    profiles = _profiles()
    tuned = profiles[0].baseline
    start = {name: getattr(tuned, name) for name in CANDIDATES}
    args.out.mkdir(parents=True, exist_ok=True)
    trials = []

    def score(setting: Setting) -> Score:
        rows = _fly(profiles, setting, args.episodes, args.seed)
        landed, offset = total(rows)
        trials.append({**setting, "landed": landed, "episodes": args.episodes * len(rows), "offset_cm": offset,
                       **{f"{r['scenario']} landed": r["landed"] for r in rows},
                       **{f"{r['scenario']} offset_cm": r["offset_cm"] for r in rows}})  # fmt: skip
        pd.DataFrame(trials).to_csv(args.out / "trials.csv", index=False)
        print(f"{len(trials):3d}  {landed}/{args.episodes * len(rows)} landed, {offset:.3f} cm  {setting}", flush=True)
        return landed, offset

    best, seen = coordinate_search(score, start, CANDIDATES, args.passes, args.tolerance)
    landed, offset = seen[setting_key(best)]
    print(f"\nstart:  {start}\nchosen: {best} ({landed} landed, {offset:.3f} cm; seed {args.seed}, "
          f"{args.episodes} episodes per scenario, {len(seen)} settings)\n")  # fmt: skip
    print(yaml.safe_dump({"baseline": {"crazyflie_pid": best}}, sort_keys=False), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
