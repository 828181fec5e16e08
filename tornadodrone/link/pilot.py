"""The agent as the flight sees it: the observation's components in, a position target out.

The mapping itself is the agent's (:class:`~tornadodrone.policy.agent.Agent`: its observation
ranges, :func:`~tornadodrone.env.action.action_target` with its action scale and mode, its policy rate);
this module adds what a flight needs on top: limits checked before connecting (an action scale
above 1 m, the pad size from the training profile) and a NaN target whenever the action is not
finite, so the supervisor lands instead of sending it.
"""

from __future__ import annotations

import numpy as np
import yaml

from tornadodrone.errors import BadInputError
from tornadodrone.policy.agent import Agent
from tornadodrone.profiles import ProfileError, parse_profile

MAX_ACTION_SCALE_M = 1.0  # a larger step per policy period is no landing policy


class FlightPilot:
    """The trained agent plus the pad it was trained on.

    Raises:
        BadInputError: the agent cannot fly (action scale above 1 m, a training profile that
            is not a valid profile) (exit 2).
    """

    def __init__(self, agent: Agent) -> None:
        self.agent = agent
        if not agent.action_scale_m <= MAX_ACTION_SCALE_M:
            raise BadInputError(f"{agent.source}: action_scale_m {agent.action_scale_m} is above "
                                f"{MAX_ACTION_SCALE_M} m")  # fmt: skip
        try:
            trained = parse_profile(yaml.safe_load(agent.actor.meta.get("profile", "{}")) or {},
                                    f"{agent.source} metadata profile")  # fmt: skip
        except yaml.YAMLError:
            raise BadInputError(f"{agent.source}: metadata profile is not valid YAML") from None
        except ProfileError as exc:
            raise BadInputError(str(exc)) from None
        self.pad_size_m = trained.env.pad.size_m
        self.policy_hz = agent.policy_hz

    def target(self, drone_pos_m: np.ndarray, raw_obs: np.ndarray) -> np.ndarray:
        """The position target (3,) [m, world]; NaN where the agent's action was not finite.

        Args:
            drone_pos_m: (3,) [m, world] the drone's measured position.
            raw_obs: (15,) the observation's components in SI units (the agent normalises them).
        """
        action = np.asarray(self.agent.act(self.agent.observe(raw_obs)), float)
        action = np.where(np.isfinite(action), action, np.nan)  # inf would clip to a finite target: refuse it
        return self.agent.action_target(drone_pos_m, action, raw_obs)
