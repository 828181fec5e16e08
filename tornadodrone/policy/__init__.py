"""The agent: a pickle-free actor file, fast batch inference (training lives in ``policy.train``)."""

from tornadodrone.policy.actor import MlpActor, PolicyError

__all__ = ["MlpActor", "PolicyError"]
