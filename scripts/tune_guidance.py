"""Tune a trained residual actor's guidance law on a selection seed: `python scripts/tune_guidance.py ACTOR OUT`.

The last step of the bundled agent's recipe (docs/agent.md). The network is kept; the
constants of the law its residual is added to are chosen by grid: every combination of
``--grid FIELD=V1,V2,...`` (repeatable; a field given once replaces the default grid's entry for
it; one value fixes it), plus the actor's own guidance, flies every scenario of the results table
for ``--episodes`` episodes of ``--seed``. The rule is ``select_actor.py``'s: the highest mean
success, successes at most ``--tie-episodes`` episodes short of the best counting as tied, then
the most scenarios landed closer than the EKF + PID baseline on the same episodes (issue 12's
goal; the baseline flies first, ``--mean-only`` leaves it out), then the smallest mean touchdown
offset. ``OUT`` is written as ``set_guidance.py`` writes (the card's ``guidance_changes`` says
what changed from what); the choice is printed with every candidate's line. The search is
staged: the fields of ``LATER_STAGES`` are held at the actor's own values while the rest of the
grid is flown; then each stage's fields (the residual's scales and the settle rule; then the turn
gate with the step cap and the push it trades with) fly every combination of their grid values
on the choice so far; the rule picks among everything flown (at most 145 settings of the default
grid, 108 + 26 + 11; ``--full-grid`` flies all 5832). A field the grid does not name keeps the
actor's own value.
Measured reason for tuning at all (round 6): one guidance does not fit every seed of
``tornado.yaml``. Round 5's (lookahead 0.5 s, radius 0.1 m + 0.3 s x pad speed) lands seed 2's
chases 40 % of the time; radius 0.15 m instead lands them 100 % (100 episodes, seed 2000). Tuned,
seeds 1-4 each meet issue 12's success bars.
Bad input: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path
from typing import NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pydantic import ValidationError  # noqa: E402
from select_actor import (  # noqa: E402
    REPORTED_SEED,
    choose,
    closer_count,
    means,
    score_agent,
    score_baseline,
    score_line,
)
from set_guidance import guidance_diff, load_residual, set_guidance  # noqa: E402

from tornadodrone.errors import BadInputError  # noqa: E402
from tornadodrone.policy.train import EVAL_SEED  # noqa: E402
from tornadodrone.profiles import GuidanceConfig  # noqa: E402

# The law's descend check measured from the pad a short time ahead instead of from the aim point,
# so no radius growth with speed is needed to land a chase (round 6, 100 episodes, seed 2000: seed 1's
# network at lookahead 0.55 s, radius 0.07 m from the pad 0.1 s ahead lands LMPL 1.74 cm and CHASE
# 98 % at 2.63 cm; on the re-tuned baseline's law of round 4, lookahead 0.5 s and radius 0.1 m +
# 0.45 s x pad speed around the aim point, 2.75 cm and 99 % at 4.08 cm), and the gate that keeps the
# horizontal residual off over a still pad (round 5: SPL 1.48 -> 0.48 cm on the bundled network),
# and the horizontal residual's scale: tuned seeds 1-4 land CHASE at 2.39-3.28 cm with all of it and
# 1.79-2.71 cm with half (round 7, 200 episodes, seed 7; CMPL and CTL move by -0.5 to +0.4 cm).
DEFAULT_GRID: dict[str, tuple[float | None, ...]] = {
    "lookahead_s": (0.5, 0.55, 0.6),
    "descend_radius_m": (0.07, 0.1),
    "descend_lookahead_s": (0.0, 0.05, 0.1),
    "max_step_speed_s": (0.0, 0.8, 1.2),
    "final_push_m": (0.05, 0.2),
    "residual_xy_still_mps": (0.1,),
    "residual_xy_full_mps": (0.15,),
    "residual_xy_gain": (1.0, 0.5, 0.25),
    "residual_z_still_gain": (1.0, 0.5, 0.3),
    "settle_speed_mps": (None, 0.1, 0.15),
    "residual_xy_turn_window_s": (0.0, 1.0),
    "residual_xy_turn_still_mps": (0.1,),
    "residual_xy_turn_full_mps": (0.2,),
}
# Round 11 added the growing step cap (0.3 m + 1.2 s x pad speed lands 0.3-0.6 m/s pads 97.5 % instead of
# 89.5 %, 200 episodes, seed 1), the 20 cm push and scales down to a quarter (the bundled network's law,
# chosen on the selection seed by small full grids); round 12 the height residual's still-pad scale; round 13
# the settle rule over a still pad (with all of the height residual there, the bundled network lands SPL 0.25 cm,
# SPL-WD-4500 0.70 and SPL-WD-8500 2.04 instead of 0.49 / 0.76 / 2.11 cm, 100 episodes, seed 2000) and the still-pad
# gate at 0.1-0.15 m/s instead of round 5's 0.03-0.08: the observation's pad velocity (mocap differences, 50 ms
# low-pass) wanders past 0.03 m/s over a still pad and let the horizontal residual on there (the bundle: SPL-WD-4500
# 0.72 -> 0.60, SPL-WD-8500 2.01 -> 1.88, LMPL 1.43 -> 1.36 cm).
# Searched last, on the law the rest of the grid chose (``--full-grid``: every combination). Replayed
# from round 7's full runs of seeds 1-4, the staged search flies 21 of 55 settings and picks laws landing
# 1.88 / 2.05 / 2.00 / 2.35 cm on the selection seed against the full grid's 1.77 / 2.05 / 1.88 / 2.35.
LATER_FIELDS = ("residual_xy_gain", "residual_z_still_gain", "settle_speed_mps")
# Round 14: the turn gate keeps the horizontal residual off while the pad's velocity estimate has not
# changed by 0.1-0.2 m/s within 1 s, a straight run, where the law's constant-velocity prediction is
# right; with it the gentler step cap and the shallow push land the chase, which the residual spread
# (the bundle, 100 episodes, seed 2000: CHASE 1.33 cm; the gate 0.89; the gate, a 0.8 s cap and a 5 cm
# push 0.66, the baseline 0.72). Flown together, last, on the choice so far.
TURN_FIELDS = ("residual_xy_turn_window_s", "max_step_speed_s", "final_push_m")
LATER_STAGES = (LATER_FIELDS, TURN_FIELDS)
HELD_FIRST = (*LATER_FIELDS, "residual_xy_turn_window_s")  # the step cap and the push fly in the first stage too


def parse_grid(entries: list[str]) -> dict[str, tuple[float | None, ...]]:
    """``DEFAULT_GRID`` with each ``FIELD=V1,V2`` entry replacing its field (``none``: unset, for a
    field that may be unset); BadInputError on a bad one."""
    grid = dict(DEFAULT_GRID)
    for entry in entries:
        key, sep, values = entry.partition("=")
        if not sep or key not in GuidanceConfig.model_fields:
            raise BadInputError(f"--grid {entry!r}: expected FIELD=V1,V2,... with FIELD one of "
                                f"{', '.join(GuidanceConfig.model_fields)}")  # fmt: skip
        try:
            grid[key] = tuple(None if v.strip().lower() == "none" else float(v) for v in values.split(","))
        except ValueError:
            raise BadInputError(f"--grid {entry!r}: {values!r} is not a comma-separated list of numbers") from None
    return grid


def candidates(base: GuidanceConfig, grid: dict[str, tuple[float | None, ...]]) -> list[GuidanceConfig]:
    """``base`` first, then each grid combination that is a valid law and differs from it."""
    out = [base]
    for combo in itertools.product(*grid.values()):
        try:
            g = GuidanceConfig.model_validate({**base.model_dump(), **dict(zip(grid, combo, strict=True))})
        except ValidationError as exc:
            raise BadInputError(f"--grid {dict(zip(grid, combo, strict=True))}: {exc.errors()[0]['msg']}") from None
        if g not in out:
            out.append(g)
    return out


def stage_grids(grid: dict[str, tuple[float | None, ...]], stages: tuple[tuple[str, ...], ...],
                base: GuidanceConfig) -> list[dict[str, tuple[float | None, ...]]]:  # fmt: skip
    """The staged search's grids: first the whole grid with ``HELD_FIRST``'s fields (of those that
    a stage names) at ``base``'s, the actor's own, values; then each stage's fields with their grid
    values, each flown on the choice so far. No stages: the whole grid, once."""
    held = {k for stage in stages for k in stage} & set(HELD_FIRST)
    first = {k: ((getattr(base, k),) if k in held else v) for k, v in grid.items()}
    return [first, *({k: v for k, v in grid.items() if k in stage} for stage in stages)]


def describe(g: GuidanceConfig, base: GuidanceConfig) -> str:
    changed = guidance_diff(base, g)
    return " ".join(f"{k}={'none' if v is None else f'{v:g}'}" for k, v in changed.items()) or "as trained"


class Flown(NamedTuple):
    """One law the search flew, with its per-scenario (success, offset cm)."""

    law: GuidanceConfig
    per: dict[str, tuple[float, float]]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("actor", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2000)
    ap.add_argument("--tie-episodes", type=int, default=1, help="successes this many episodes apart are tied")
    ap.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2", help="replace one field's values")
    ap.add_argument("--full-grid", action="store_true", help="fly every combination instead of the staged search")
    ap.add_argument("--mean-only", action="store_true",
                    help="choose among the tied by mean offset alone, without flying the baseline")  # fmt: skip
    args = ap.parse_args(argv)
    if args.seed in (EVAL_SEED, REPORTED_SEED):
        print(f"--seed {args.seed}: the selection seed must differ from the training evaluation's "
              f"({EVAL_SEED}) and the reported one ({REPORTED_SEED})", file=sys.stderr)  # fmt: skip
        return 2
    try:
        agent = load_residual(args.actor)
        base = agent.guidance
        grid = parse_grid(args.grid)
        first, *later = stage_grids(grid, () if args.full_grid else LATER_STAGES, base)
        closer = None
        if not args.mean_only:
            baseline = score_baseline(args.episodes, args.seed)
            print(score_line("baseline", *means(baseline), baseline), flush=True)
            closer = lambda f: closer_count(f.per, baseline)  # noqa: E731
        results: list[tuple[float, float, Flown]] = []

        def fly(laws: list[GuidanceConfig]) -> None:
            for g in laws:
                if any(g == r[2].law for r in results):
                    continue
                agent.guidance = g
                success, offset, per = score_agent(agent, args.episodes, args.seed)
                flown = Flown(g, per)
                wins = "" if closer is None else f" [closer than the baseline on {closer(flown)}]"
                print(score_line(describe(g, base), success, offset, per) + wins, flush=True)
                results.append((success, offset, flown))

        fly(candidates(base, first))
        for stage in later:
            fly(candidates(choose(results, args.episodes, args.tie_episodes, closer)[2].law, stage))
        success, offset, best = choose(results, args.episodes, args.tie_episodes, closer)
        set_guidance(args.actor, args.out, guidance_diff(base, best.law))
    except BadInputError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{args.out}: cannot write ({exc.strerror or exc})", file=sys.stderr)
        return 2
    wins = "" if closer is None else f", closer than the baseline on {closer(best)} of {len(best.per)}"
    print(f"chosen: {describe(best.law, base)} (success {100 * success:.2f} %, offset {offset:.2f} cm{wins}; "
          f"{args.episodes} episodes per scenario, seed {args.seed}; {len(results)} settings flown) "
          f"-> {args.out}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
