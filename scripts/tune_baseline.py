"""Grid-tune the EKF + PID baseline for one controller: `python scripts/tune_baseline.py [--controller crazyflie-pid]`.

The way docs/controllers.md describes the baseline's tuning: a grid over ``lookahead_s``,
``descend_radius_m``, ``descend_step_m`` and the radius's growth with pad speed (``--radius-speed``,
``descend_radius_speed_s:descend_radius_speed_above_mps`` pairs to try; default ``0:0`` only, the
fixed radius of the first two rounds) and where the radius is measured from
(``--descend-lookahead``, ``descend_lookahead_s`` values to try, ``none`` for the aim point; default
``none`` only) and the final push under the pad top (``--final-push``, ``final_push_m`` values to
try; default the scenarios' own) and the step cap (``--max-step``, ``max_step_m:max_step_speed_s``
pairs to try, the cap growing with the pad's speed above the scenarios' ``max_step_speed_above_mps``;
default the scenarios' own) and the settle rule over a still pad (``--settle``, ``settle_speed_mps``
values to try, ``none`` for off; default the scenarios' own), scored by the mean success over one
scenario per pad motion family (spl static, lmpl linear, cmpl curved, ctl complex; realism on), 60
episodes each, seed 5; ties go to the smaller mean touchdown offset.
Prints the ranking (best first) and the scenario profiles' current constants for comparison.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, resolve_profile, with_controller

FAMILIES = ("spl", "lmpl", "cmpl", "ctl")
LOOKAHEAD_S = (0.2, 0.3, 0.4, 0.5, 0.6)
DESCEND_RADIUS_M = (0.1, 0.15, 0.2, 0.25)
DESCEND_STEP_M = (0.15, 0.25, 0.35)


def score(profiles, baseline_update: dict, episodes: int, seed: int) -> tuple[float, float, list[float]]:
    """(mean success, mean offset [cm], success per family) of the baseline with ``baseline_update``."""
    rates, offsets = [], []
    for prof in profiles:
        b = prof.baseline.model_copy(update=baseline_update)
        res = run_scenario(prof, lambda n, dt, b=b: EkfPidBaseline(n, dt, b), episodes, seed)
        rates.append(res.summary["success_rate"])
        offsets.append(res.summary["precision_cm"]["mean"])
    return float(np.mean(rates)), float(np.nanmean(offsets)), rates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="crazyflie-pid")
    ap.add_argument("--episodes", type=int, default=60)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--radius-speed", default="0:0", help="comma-separated k:v0 pairs, descend_radius_speed_s [s]"
                    " : descend_radius_speed_above_mps [m/s]")
    ap.add_argument("--descend-lookahead", default="none", help="comma-separated descend_lookahead_s [s] to try;"
                    " none: the radius around the aim point")
    ap.add_argument("--final-push", default="", help="comma-separated final_push_m [m] to try; default the"
                    " scenarios' own")
    ap.add_argument("--max-step", default="", help="comma-separated m:k pairs, max_step_m [m] : max_step_speed_s"
                    " [s]; default the scenarios' own")
    ap.add_argument("--settle", default="", help="comma-separated settle_speed_mps [m/s] to try, none: off;"
                    " default the scenarios' own")
    args = ap.parse_args()
    descend_lookahead = [None if v == "none" else float(v) for v in args.descend_lookahead.split(",")]
    radius_speed = [tuple(float(x) for x in pair.split(":")) for pair in args.radius_speed.split(",")]
    profiles = [with_controller(load_profile(resolve_profile(f, "scenarios")), args.controller) for f in FAMILIES]
    current = profiles[0].baseline
    final_push = [float(v) for v in args.final_push.split(",")] if args.final_push else [current.final_push_m]
    max_step = ([tuple(float(x) for x in pair.split(":")) for pair in args.max_step.split(",")] if args.max_step
                else [(current.max_step_m, current.max_step_speed_s)])  # fmt: skip
    settle = ([None if v == "none" else float(v) for v in args.settle.split(",")] if args.settle
              else [current.settle_speed_mps])  # fmt: skip
    base = score(profiles, {}, args.episodes, args.seed)
    print(f"current (lookahead {current.lookahead_s}, radius {current.descend_radius_m}, step "
          f"{current.descend_step_m}, radius per speed {current.descend_radius_speed_s}:"
          f"{current.descend_radius_speed_above_mps}, descend lookahead {current.descend_lookahead_s}, final push "
          f"{current.final_push_m}, step cap {current.max_step_m}:{current.max_step_speed_s}, settle "
          f"{current.settle_speed_mps}): "
          f"success {base[0]:.3f}, "
          f"offset {base[1]:.2f} cm, per family {base[2]}")
    rows = []
    grid = itertools.product(LOOKAHEAD_S, DESCEND_RADIUS_M, DESCEND_STEP_M, radius_speed, descend_lookahead,
                             final_push, max_step, settle)  # fmt: skip
    for la, rad, step, (rs, above), dla, push, (cap, cap_k), settle_mps in grid:
        upd = {"lookahead_s": la, "descend_radius_m": rad, "descend_step_m": step, "descend_radius_speed_s": rs,
               "descend_radius_speed_above_mps": above, "descend_lookahead_s": dla, "final_push_m": push,
               "max_step_m": cap, "max_step_speed_s": cap_k, "settle_speed_mps": settle_mps}
        s, off, per = score(profiles, upd, args.episodes, args.seed)
        rows.append((-s, off, la, rad, step, f"{rs}:{above}", dla, push, f"{cap}:{cap_k}", settle_mps, per))
    rows.sort(key=lambda r: r[:2])
    for neg, off, la, rad, step, rs, dla, push, cap, settle_mps, per in rows[:10]:
        print(f"lookahead {la} radius {rad} step {step} radius per speed {rs} descend lookahead {dla} final push "
              f"{push} step cap {cap} settle {settle_mps}: success {-neg:.3f}, offset {off:.2f} cm, per family "
              f"{[round(p, 3) for p in per]}", flush=True)


if __name__ == "__main__":
    main()
