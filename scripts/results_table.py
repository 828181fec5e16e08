"""The results table: `python scripts/results_table.py [--episodes 500] [--seed 1] [--policy F] [--agent-only]`.

Runs the bundled agent (or ``--policy``) and the EKF + PID baseline over the eight paper scenarios plus ``chase``
and ``chase-wd-8500``, once with each onboard controller (``dsl`` at 240 Hz without rotor lag,
``crazyflie-pid`` at 1000 Hz with its 0.03 s lag: each controller's own rate and lag, as
``--controller`` gives them), and prints a markdown table: per cell the success rate with its
95 % Wilson interval and the touchdown offset (precision) mean ± std [cm] over the landings.
The same seed gives every cell the same episode seeds. Bad input: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.errors import BadInputError
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import BUNDLED_POLICY, Agent
from tornadodrone.profiles import MAX_EPISODES, SCENARIOS, SEED_MAX, load_profile, resolve_profile, with_controller

TABLE_SCENARIOS = (*SCENARIOS, "chase", "chase-wd-8500")
CONTROLLERS = ("dsl", "crazyflie-pid")


def cell(summary: dict) -> str:
    """``success % [lo-hi] · mean ± std cm`` of one scenario summary (``-`` where nothing landed)."""
    lo, hi = summary["success_ci95"]
    prec = summary["precision_cm"]
    offset = "-" if prec["mean"] != prec["mean"] else f"{prec['mean']:.1f} ± {prec['std']:.1f} cm"
    return f"{100 * summary['success_rate']:.1f} % [{100 * lo:.1f}–{100 * hi:.1f}] · {offset}"


def run_table(episodes: int, seed: int, log=print, policy: Path = BUNDLED_POLICY, baseline: bool = True) -> str:
    """Evaluate every (scenario, controller, agent|baseline) and return the markdown table."""
    agent = Agent.load(policy)
    who_runs = ("agent", "baseline") if baseline else ("agent",)
    columns = [(who, ctl) for who in who_runs for ctl in CONTROLLERS]
    rows = []
    for name in TABLE_SCENARIOS:
        base_prof = load_profile(resolve_profile(name, "scenarios"))
        cells = []
        for who, ctl in columns:
            prof = with_controller(base_prof, ctl)
            t0 = time.perf_counter()
            if who == "agent":
                res = run_scenario(agent.fit(prof), lambda n, dt: agent, episodes, seed)
            else:
                res = run_scenario(prof, lambda n, dt, p=prof: EkfPidBaseline(n, dt, p.baseline), episodes, seed)
            cells.append(cell(res.summary))
            log(f"{name:14s} {who:8s} {ctl:13s} {cells[-1]}  ({time.perf_counter() - t0:.1f} s)")
        rows.append(f"| {base_prof.name} | " + " | ".join(cells) + " |")
    head = "| scenario | " + " | ".join(f"{who}, {ctl}" for who, ctl in columns) + " |"
    rule = "|---|" + "---|" * len(columns)
    note = (f"{episodes} episodes per cell, seed {seed}; success with its 95 % Wilson interval · touchdown offset "
            "mean ± std over the landings. dsl: 240 Hz, no rotor lag; crazyflie-pid: 1000 Hz, 0.03 s rotor lag.")
    return "\n".join([note, "", head, rule, *rows]) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=500, help=f"episodes per cell, 1-{MAX_EPISODES}")
    ap.add_argument("--seed", type=int, default=1, help=f"evaluation seed, 0-{SEED_MAX}")
    ap.add_argument("--out", type=Path, default=None, help="also write the table to this markdown file")
    ap.add_argument("--policy", type=Path, default=BUNDLED_POLICY, help="actor file (default: the bundled agent)")
    ap.add_argument("--agent-only", action="store_true", help="leave out the baseline's columns")
    args = ap.parse_args(argv)
    if not 1 <= args.episodes <= MAX_EPISODES:
        print(f"--episodes: {args.episodes} is outside 1-{MAX_EPISODES}", file=sys.stderr)
        return 2
    if not 0 <= args.seed <= SEED_MAX:
        print(f"--seed: {args.seed} is outside 0-{SEED_MAX}", file=sys.stderr)
        return 2
    try:
        table = run_table(args.episodes, args.seed, log=lambda line: print(line, file=sys.stderr), policy=args.policy,
                          baseline=not args.agent_only)
    except BadInputError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    print(table)
    if args.out is not None:
        try:
            args.out.write_text(table)
        except OSError as exc:
            print(f"{args.out}: cannot write the table ({exc.strerror or exc})", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
