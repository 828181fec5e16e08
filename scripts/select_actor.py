"""Choose among actors on a selection seed: `python scripts/select_actor.py ACTOR... [--episodes 100] [--seed 2000]`.

Every actor flies every scenario of the results table (the eight paper scenarios, ``chase`` and
``chase-wd-8500``, their own controller: crazyflie-pid) for ``--episodes`` episodes of the
selection seed, which must be neither the training-time evaluation seed (1000) nor the
reported seed (1). The chosen actor has the highest mean success, where a success short of the
best by at most ``--tie-episodes`` episodes over all scenarios counts as tied (one episode in
1000 is noise, not a better actor); among the tied, the smallest mean touchdown offset wins.
Prints one line per actor and the choice. Bad input: one line, exit 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from results_table import TABLE_SCENARIOS  # noqa: E402

from tornadodrone.ekf import EkfPidBaseline  # noqa: E402
from tornadodrone.errors import BadInputError  # noqa: E402
from tornadodrone.evaluation.runner import ScenarioResult, run_scenario  # noqa: E402
from tornadodrone.policy import Agent  # noqa: E402
from tornadodrone.policy.train import EVAL_SEED  # noqa: E402
from tornadodrone.profiles import Profile, load_profile, resolve_profile  # noqa: E402

REPORTED_SEED = 1
T = TypeVar("T")


def score(path: Path, episodes: int, seed: int) -> tuple[float, float, dict[str, tuple[float, float]]]:
    """(mean success, mean offset cm, per scenario (success, offset cm)) of one actor file."""
    return score_agent(Agent.load(path), episodes, seed)


def score_agent(agent: Agent, episodes: int, seed: int) -> tuple[float, float, dict[str, tuple[float, float]]]:
    """:func:`score` of a loaded agent (its guidance as it is now)."""
    per = _per_scenario(lambda prof: run_scenario(agent.fit(prof), lambda n, dt: agent, episodes, seed))
    return *means(per), per


def score_baseline(episodes: int, seed: int) -> dict[str, tuple[float, float]]:
    """Per table scenario (success, offset cm) of the EKF + PID baseline, with the scenario's own tuning."""
    return _per_scenario(lambda prof: run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline),
                                                   episodes, seed))  # fmt: skip


def means(per: dict[str, tuple[float, float]]) -> tuple[float, float]:
    """(mean success, mean offset cm over the scenarios that landed) of a per-scenario score."""
    return float(np.mean([v[0] for v in per.values()])), float(np.nanmean([v[1] for v in per.values()]))


def _per_scenario(run: Callable[[Profile], ScenarioResult]) -> dict[str, tuple[float, float]]:
    """``run`` on every table scenario's profile -> per scenario name (success, mean offset cm)."""
    per = {}
    for name in TABLE_SCENARIOS:
        result = run(load_profile(resolve_profile(name, "scenarios")))
        per[result.name] = (result.summary["success_rate"], result.summary["precision_cm"]["mean"])
    return per


def score_line(label: str, success: float, offset: float, per: dict[str, tuple[float, float]]) -> str:
    """One candidate's line of the log: ``label``, mean success and offset, then each scenario's."""
    cells = " ".join(f"{k} {100 * v[0]:.0f}%/{v[1]:.2f}" for k, v in per.items())
    return f"{label}: success {100 * success:.2f} %, offset {offset:.2f} cm | {cells}"


def choose(results: list[tuple[float, float, T]], episodes: int, tie_episodes: int,
           closer: Callable[[T], int] | None = None) -> tuple[float, float, T]:  # fmt: skip
    """The chosen (success, offset, item): the highest mean success, where successes at most
    ``tie_episodes`` episodes (over ``episodes`` per table scenario) short of the best tie; among the
    tied, the most scenarios landed closer than the baseline (``closer(item)``; not counted when
    None), then the smallest mean offset (the first listed on a further tie)."""
    tol = tie_episodes / (episodes * len(TABLE_SCENARIOS)) + 1e-12
    top = max(r[0] for r in results)
    tied = [r for r in results if r[0] >= top - tol]
    return min(tied, key=lambda r: (-closer(r[2]) if closer else 0, r[1]))


def closer_count(per: dict[str, tuple[float, float]], baseline: dict[str, tuple[float, float]]) -> int:
    """How many scenarios ``per`` lands at a smaller mean offset than ``baseline`` (both as :func:`score_agent`'s)."""
    return sum(per[k][1] < baseline[k][1] for k in per if k in baseline)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("actors", type=Path, nargs="+")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2000)
    ap.add_argument("--tie-episodes", type=int, default=1, help="successes this many episodes apart are tied")
    args = ap.parse_args(argv)
    if args.seed in (EVAL_SEED, REPORTED_SEED):
        print(f"--seed {args.seed}: the selection seed must differ from the training evaluation's "
              f"({EVAL_SEED}) and the reported one ({REPORTED_SEED})", file=sys.stderr)  # fmt: skip
        return 2
    results = []
    try:
        for path in args.actors:
            success, offset, per = score(path, args.episodes, args.seed)
            print(score_line(str(path), success, offset, per), flush=True)
            results.append((success, offset, str(path)))
    except BadInputError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    success, offset, chosen = choose(results, args.episodes, args.tie_episodes)
    print(f"chosen: {chosen} (success {100 * success:.2f} %, offset {offset:.2f} cm; "
          f"{args.episodes} episodes per scenario, seed {args.seed})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
