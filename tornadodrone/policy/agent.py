"""The agent as a controller: an actor plus everything it was trained with, all read from its file.

An :class:`Agent` turns measurements into PID targets exactly as training did: it normalises
the observation with the ranges it was trained with, acts, and maps the action through
:func:`tornadodrone.env.action.action_target` with its own action scale, at its own policy
rate. Eval, flight and the emulator use it; nothing falls back to a default. An actor file
that lacks what is needed, and a scenario the agent was not trained for (another policy rate,
another observation layout), are refused with one line (:class:`PolicyError`) naming both.

What the actor file must carry (metadata, strings; :func:`training_meta` writes them):

| key | meaning |
|---|---|
| ``action_scale_m`` | [m] target offset per unit action, > 0 |
| ``action_mode`` | ``offset`` or ``residual`` (:mod:`tornadodrone.env.action`); absent: ``offset`` |
| ``guidance`` | JSON of the ``GuidanceConfig`` a ``residual`` action is added to |
| ``policy_hz`` | [Hz] the rate the actor acts at |
| ``profile`` | YAML of the training profile; its ``env.observation`` ranges normalise the observation |
| ``observation_layout`` | ``env.observation.OBS_LAYOUT`` it was trained on (see below) |

Files of format ``tornadodrone-actor/1`` written before ``observation_layout`` existed have
``obs_dim`` 15, and the only layout there was: ``OBS_LAYOUT``. Files written before
``action_mode`` existed act in the only mode there was: ``offset``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, get_args

import numpy as np
import yaml
from pydantic import ValidationError

from tornadodrone import jsonfile
from tornadodrone.env.action import PadTurnMemory, action_target
from tornadodrone.env.observation import OBS_DIM, OBS_LAYOUT, Measurement, normalise
from tornadodrone.policy.actor import MlpActor, PolicyError, meta_float
from tornadodrone.profiles import (
    ActionMode,
    GuidanceConfig,
    ObservationConfig,
    Profile,
    field_path,
    with_law_changes,
)

ACT_DIM = 3


def training_meta(profile: Profile) -> dict[str, str]:
    """The metadata an actor trained with ``profile`` carries (besides ``format`` and ``card``)."""
    return {
        "obs_dim": str(OBS_DIM),
        "act_dim": str(ACT_DIM),
        "action_scale_m": str(profile.env.action_scale_m),
        "action_mode": profile.env.action_mode,
        "guidance": json.dumps(profile.env.guidance.model_dump(mode="json")),
        "policy_hz": str(profile.env.policy_hz),
        "observation_layout": OBS_LAYOUT,
        "profile": yaml.safe_dump(profile.model_dump(mode="json"), sort_keys=False),
    }


def _number(meta: dict[str, str], key: str, source: str, kind: type) -> Any:
    if key not in meta:
        raise PolicyError(f"{source}: metadata lacks {key} (export the actor with `tornado train`)")
    try:
        value = meta_float(meta[key]) if kind is float else kind(meta[key])
    except ValueError:
        raise PolicyError(f"{source}: metadata {key} {meta[key]!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise PolicyError(f"{source}: metadata {key} {meta[key]!r} must be a positive finite number")
    return value


def _observation(meta: dict[str, str], source: str) -> ObservationConfig:
    if "profile" not in meta:
        raise PolicyError(f"{source}: metadata lacks profile (the observation ranges it was trained with)")
    try:
        data = yaml.safe_load(meta["profile"])
        return ObservationConfig.model_validate(data["env"]["observation"])
    except (yaml.YAMLError, TypeError, KeyError):
        raise PolicyError(f"{source}: metadata profile has no env.observation") from None
    except ValidationError as exc:
        raise PolicyError(f"{source}: metadata profile env.observation: {exc.errors()[0]['msg']}") from None


def _action(meta: dict[str, str], source: str) -> tuple[str, GuidanceConfig]:
    mode = meta.get("action_mode", "offset")
    if mode not in get_args(ActionMode):
        raise PolicyError(f"{source}: metadata action_mode {mode[:40]!r} is not offset or residual")
    if mode == "offset" and "guidance" not in meta:
        return mode, GuidanceConfig()  # unused by offset actions
    if "guidance" not in meta:
        raise PolicyError(f"{source}: metadata lacks guidance (the law its residual actions are added to)")
    try:
        return mode, GuidanceConfig.model_validate(jsonfile.loads(meta["guidance"]))
    except json.JSONDecodeError:
        raise PolicyError(f"{source}: metadata guidance is not JSON") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        where = f"guidance.{field_path(err['loc'])}" if err["loc"] else "guidance"  # a whole-model check has no field
        raise PolicyError(f"{source}: metadata {where}: {err['msg']}") from None


class Agent:
    """The trained agent; a ``Controller`` for :func:`tornadodrone.evaluation.runner.run_scenario`.

    Attributes:
        actor: the network, ``act(obs (n, 15)) -> action (n, 3)`` in [-1, 1].
        source: where it came from (the file), named in every refusal.
        action_scale_m: [m] target offset per unit action.
        policy_hz: [Hz] the rate it acts at.
        observation: the clip ranges its observation is normalised with.
        observation_layout: the observation layout it was trained on.
        action_mode: ``offset`` or ``residual``.
        guidance: the guidance law a ``residual`` action is added to.
        zero_residual: fly the guidance law alone (action 0), to measure what the network adds.
        guidance_changes: the fields :meth:`with_guidance` changed from the trained law (empty: as trained).
    """

    name = "agent"
    zero_residual = False

    def __init__(
        self,
        actor: MlpActor,
        source: str,
        action_scale_m: float,
        policy_hz: int,
        observation: ObservationConfig,
        observation_layout: str = OBS_LAYOUT,
        action_mode: str = "offset",
        guidance: GuidanceConfig | None = None,
    ) -> None:
        self.actor, self.source = actor, source
        self.action_scale_m, self.policy_hz = float(action_scale_m), int(policy_hz)
        self.observation, self.observation_layout = observation, observation_layout
        self.action_mode, self.guidance = action_mode, guidance or GuidanceConfig()
        self.guidance_changes: dict[str, object] = {}
        self._turns: PadTurnMemory | None = None  # the turn gate's memory, made for the current guidance

    @classmethod
    def from_actor(cls, actor: MlpActor, source: str = "<actor>") -> Agent:
        """The agent an actor's metadata describes; :class:`PolicyError` if it lacks anything."""
        meta = actor.meta
        layout = meta.get("observation_layout")
        if layout is None and actor.obs_dim == OBS_DIM:
            layout = OBS_LAYOUT  # format 1 before the key existed: the only layout there was
        if layout is None:
            raise PolicyError(f"{source}: metadata lacks observation_layout")
        scale = _number(meta, "action_scale_m", source, float)
        hz = _number(meta, "policy_hz", source, int)
        mode, guidance = _action(meta, source)
        return cls(actor, source, scale, hz, _observation(meta, source), layout, mode, guidance)

    @classmethod
    def load(cls, path: str | Path) -> Agent:
        """Read an actor file as an agent; :class:`PolicyError` (one line naming the file) if unusable."""
        return cls.from_actor(MlpActor.load(path), str(path))

    def law_only(self) -> Agent:
        """This agent with its network's residual zeroed: the guidance law it was trained on, alone.

        Raises:
            PolicyError: an ``offset`` agent, which has no law (action 0 holds the drone where it is).
        """
        if self.action_mode != "residual":
            raise PolicyError(f"{self.source}: an offset-mode actor has no guidance law to fly alone")
        return self._copy(self.guidance, zero_residual=True)

    def with_guidance(self, changes: dict[str, object]) -> Agent:
        """This agent flying its trained network on a changed guidance law (an ablation).

        ``changes`` maps :class:`~tornadodrone.profiles.GuidanceConfig` fields to values; a field
        set to its default switches that gate or term off. Raises :class:`PolicyError` naming the
        field for an unknown field, a bad value, or an ``offset`` agent.
        """
        if self.action_mode != "residual":
            raise PolicyError(f"{self.source}: an offset-mode actor has no guidance law to change")
        try:
            guidance = with_law_changes(self.guidance, changes, "guidance")
        except ValueError as exc:
            raise PolicyError(str(exc)) from None
        agent = self._copy(guidance, self.zero_residual)
        agent.guidance_changes = {**self.guidance_changes, **changes}
        return agent

    def _copy(self, guidance: GuidanceConfig, zero_residual: bool) -> Agent:
        """The same network flying ``guidance``, with a fresh turn-gate memory."""
        agent = Agent(self.actor, self.source, self.action_scale_m, self.policy_hz, self.observation,
                      self.observation_layout, self.action_mode, guidance)  # fmt: skip
        agent.zero_residual, agent.guidance_changes = zero_residual, dict(self.guidance_changes)
        return agent

    # ------------------------------------------------------------------ scenario contract
    def check(self, profile: Profile) -> None:
        """Refuse a scenario this agent was not trained for (policy rate, observation layout or size)."""
        env, who = profile.env, f"{self.source}: scenario {profile.name}"
        if env.policy_hz != self.policy_hz:
            raise PolicyError(f"{who} runs at {env.policy_hz} Hz, the actor was trained at {self.policy_hz} Hz")
        if self.observation_layout != OBS_LAYOUT or self.actor.obs_dim != OBS_DIM:
            raise PolicyError(f"{who} observes {OBS_LAYOUT} ({OBS_DIM}), the actor was trained on "
                              f"{self.observation_layout} ({self.actor.obs_dim})")  # fmt: skip
        if self.actor.act_dim != ACT_DIM:
            raise PolicyError(f"{who} takes {ACT_DIM} actions, the actor gives {self.actor.act_dim}")

    def fit(self, profile: Profile) -> Profile:
        """``profile`` as this agent flies it (its action scale and observation ranges), after :meth:`check`.

        The run folder saves this profile, so it records what actually flew.
        """
        self.check(profile)
        env = profile.env.model_copy(update={"action_scale_m": self.action_scale_m, "observation": self.observation,
                                             "action_mode": self.action_mode, "guidance": self.guidance})  # fmt: skip
        return profile.model_copy(update={"env": env})

    def describe(self) -> dict:
        """What this controller flies with (``run.json``'s ``controller_config``)."""
        return {"name": self.name, "policy": self.source, "action_scale_m": self.action_scale_m,
                "action_mode": self.action_mode, "zero_residual": self.zero_residual,
                "guidance": self.guidance.model_dump(mode="json"), "guidance_changes": dict(self.guidance_changes),
                "policy_hz": self.policy_hz, "observation_layout": self.observation_layout,
                "observation": self.observation.model_dump(mode="json")}  # fmt: skip

    # ------------------------------------------------------------------ acting
    def observe(self, raw_obs: np.ndarray) -> np.ndarray:
        """Observation components (n, 15) [SI] -> the actor's input (n, 15) float32 in [-1, 1]."""
        return normalise(raw_obs, self.observation)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised observation (n, 15) -> action (n, 3) in [-1, 1]; zeros when :attr:`zero_residual`."""
        if self.zero_residual:
            return np.zeros((*np.shape(obs)[:-1], self.actor.act_dim), np.float32)
        return self.actor.act(obs)

    def action_target(self, pos_m: np.ndarray, action: np.ndarray, raw_obs: np.ndarray) -> np.ndarray:
        """PID targets (n, 3) or (3,) [m, world] for ``action``, in this agent's action mode.

        Call it once per policy step: with the law's turn gate on it also steps the gate's memory.
        """
        memory = self._turn_memory()
        turn = None if memory is None else memory.update(raw_obs)
        return action_target(pos_m, action, self.action_scale_m, self.action_mode, raw_obs, self.guidance, turn)

    def target(self, pos_m: np.ndarray, raw_obs: np.ndarray) -> np.ndarray:
        """PID targets (n, 3) or (3,) [m, world] from the measured position and the raw observation."""
        return self.action_target(pos_m, self.act(self.observe(raw_obs)), raw_obs)

    # ------------------------------------------------------------------ Controller protocol
    def reset(self, mask: np.ndarray, m: Measurement) -> None:
        """Start the episodes in ``mask`` (n,): the turn gate forgets their pads' past (the actor has no memory)."""
        memory = self._turn_memory()
        if memory is not None:
            memory.reset(mask, m.raw_obs)

    def _turn_memory(self) -> PadTurnMemory | None:
        """The turn gate's memory for the current guidance (which a tune may swap); None when off."""
        if self.action_mode != "residual":
            return None
        wanted = PadTurnMemory.for_law(self.guidance, self.policy_hz)
        if wanted is None or self._turns is None or self._turns.window_steps != wanted.window_steps:
            self._turns = wanted
        return self._turns

    def targets(self, m: Measurement, active: np.ndarray | None = None) -> np.ndarray:
        return self.target(m.drone_pos, m.raw_obs)
