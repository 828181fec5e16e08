"""The agent: a pickle-free actor file, fast batch inference (training lives in ``policy.train``)."""

from pathlib import Path

from tornadodrone.policy.actor import MlpActor, PolicyError

# The agent shipped with the package (see MODEL_CARD.md beside it).
BUNDLED_POLICY = Path(__file__).resolve().parents[1] / "policies" / "tornado.safetensors"

__all__ = ["BUNDLED_POLICY", "MlpActor", "PolicyError"]
