"""Change a residual actor's guidance law: `python scripts/set_guidance.py ACTOR OUT FIELD=VALUE...`.

Writes ``OUT``: the network of ``ACTOR`` unchanged, its ``guidance`` metadata (the law its
residual actions are added to, which eval, flight and the emulator read) with the given
``GuidanceConfig`` fields set, and a ``guidance_changes`` entry in its card saying what changed,
from what (``was``), to what (``now``), and what the network was trained with (``trained_with``, from
the training profile; entries written before round 11 have only ``trained_with``, meaning the value
before the change). The ``profile`` metadata (the
profile that trained it) is left as it was. For example the fast-pad descend radius
(``descend_radius_speed_s=4 descend_radius_speed_above_mps=0.5``), which acts only on pads faster
than any in the bundled agent's training (its measured trade is in CHANGELOG.md).
Bad input: one line on stderr, exit 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pydantic import ValidationError

from tornadodrone.errors import BadInputError
from tornadodrone.policy import Agent
from tornadodrone.profiles import GuidanceConfig, parse_profile_text


def load_residual(path: Path) -> Agent:
    """The agent of actor file ``path``; BadInputError unless it acts in residual mode (has a guidance law)."""
    agent = Agent.load(path)
    if agent.action_mode != "residual":
        raise BadInputError(f"{path}: acts in {agent.action_mode} mode; only a residual actor has a guidance law")
    return agent


def guidance_diff(old: GuidanceConfig, new: GuidanceConfig) -> dict[str, float | None]:
    """The fields of ``new`` whose values differ from ``old``'s, with ``new``'s values."""
    return {k: v for k, v in new.model_dump().items() if v != getattr(old, k)}


def trained_guidance(agent: Agent) -> GuidanceConfig:
    """The guidance law of the profile that trained ``agent`` (its file's ``profile``, which every agent has)."""
    return parse_profile_text(agent.actor.meta["profile"], "embedded profile").env.guidance


def set_guidance(src: Path, dst: Path, changes: dict[str, float | None]) -> GuidanceConfig:
    """Copy actor ``src`` to ``dst`` with its guidance fields ``changes`` set; returns the new guidance."""
    agent = load_residual(src)
    old = agent.guidance
    try:
        new = GuidanceConfig.model_validate({**old.model_dump(), **changes})
    except ValidationError as exc:
        err = exc.errors()[0]
        raise BadInputError(f"guidance {'.'.join(map(str, err['loc']))}: {err['msg']}") from None
    actor = agent.actor
    card = actor.card
    log = card.get("guidance_changes", [])
    trained = trained_guidance(agent)
    change = {k: {"was": getattr(old, k), "now": v, "trained_with": getattr(trained, k)}
              for k, v in guidance_diff(old, new).items()}  # fmt: skip
    if change:  # the same law again is a copy, with nothing to record
        log.append(change)
    actor.meta = {**actor.meta, "guidance": json.dumps(new.model_dump(mode="json")), "card": json.dumps(card | {
        "guidance_changes": log})}  # fmt: skip
    actor.save(dst)
    Agent.load(dst)  # the file reads back as an agent
    return new


def main(argv: list[str]) -> int:
    if len(argv) < 3 or any("=" not in a for a in argv[2:]):
        print(__doc__.splitlines()[0], file=sys.stderr)
        return 2
    changes = {}
    for arg in argv[2:]:
        key, _, value = arg.partition("=")
        if key not in GuidanceConfig.model_fields:
            print(f"{key}: not a guidance field ({', '.join(GuidanceConfig.model_fields)})", file=sys.stderr)
            return 2
        try:
            changes[key] = float(value)
        except ValueError:
            print(f"{key}: {value!r} is not a number", file=sys.stderr)
            return 2
    try:
        new = set_guidance(Path(argv[0]), Path(argv[1]), changes)
    except BadInputError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{argv[1]}: cannot write ({exc.strerror or exc})", file=sys.stderr)
        return 2
    print(f"{argv[1]}: guidance {new.model_dump()}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
