"""Bundle a trained actor: `python scripts/bundle_policy.py ACTOR [--episodes 500] [--selection TEXT]`.

Copies ``ACTOR`` (an actor file of a training run, e.g. ``RUN/actors/step_00350112.safetensors``)
to ``tornadodrone/policies/tornado.safetensors`` and writes ``MODEL_CARD.md`` beside it: the
training run's seed, steps, wall time and machine (from the actor's card and the run's
``train.json``), its action contract, how it was chosen (``--selection``), the results table of
``scripts/results_table.py`` (agent and baseline, both controllers, ten scenarios, seed 1) and
the resolved training profile. Deviations from the paper are in the training profile's header;
add the seeds' spread and anything measured beyond the table by hand.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from results_table import run_table  # noqa: E402

from tornadodrone.policy import BUNDLED_POLICY, Agent  # noqa: E402


def card_text(agent: Agent, source: Path, table: str, selection: str, episodes: int) -> str:
    """The model card of ``agent`` (bundled from ``source``) with the results ``table``."""
    card = agent.actor.card
    run = source.parent.parent if source.parent.name == "actors" else source.parent
    train_json = run / "train.json"
    train = json.loads(train_json.read_text()) if train_json.is_file() else {}
    guidance = ", ".join(f"{k} {v}" for k, v in agent.guidance.model_dump().items())
    scale = agent.action_scale_m
    if agent.action_mode == "residual":
        mode = f"residual: up to {scale} m per axis from the guidance law ({guidance})"
    else:
        mode = f"offset: up to {scale} m from the drone"
    trained = _trained(agent)
    env = trained.get("env", {})
    return f"""# TornadoDrone bundled agent

`tornado.safetensors`: the TD3 actor (SB3 MlpPolicy, ReLU hidden layers, tanh output), pickle-free.

| | |
|---|---|
| training profile | `{trained.get("name", "?")}` (resolved copy below) |
| controller | {env.get("controller", "dsl")} at {env.get("physics_hz", "?")} Hz |
| seed | {card.get("seed", train.get("seed"))} |
| env steps at this actor | {card.get("steps")} (run total {train.get("steps")}) |
| wall time at this actor | {card.get("wall_s", 0) / 60:.1f} min (run total {train.get("wall_s", 0) / 60:.1f} min) |
| machine | {train.get("machine", platform.platform())} |
| actions | {mode}, at {agent.policy_hz} Hz |
| selection | {selection} |

## Evaluation ({episodes} episodes per cell, seed 1, realism on)

`python scripts/results_table.py --episodes {episodes} --seed 1`:

{table}
## Resolved training profile

```yaml
{agent.actor.meta.get("profile", "")}```
"""


def _trained(agent: Agent) -> dict:
    """The training profile the actor file carries, as a dict."""
    return yaml.safe_load(agent.actor.meta.get("profile", "")) or {}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("actor", type=Path)
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--selection", default="(say how: e.g. scripts/select_actor.py on seed 2000)")
    args = ap.parse_args(argv)
    agent = Agent.load(args.actor)  # refuses a file that cannot fly before anything is copied
    BUNDLED_POLICY.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(args.actor, BUNDLED_POLICY)
    table = run_table(args.episodes, 1, log=lambda line: print(line, file=sys.stderr), policy=BUNDLED_POLICY)
    text = card_text(agent, args.actor, table, args.selection, args.episodes)
    (BUNDLED_POLICY.parent / "MODEL_CARD.md").write_text(text)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
