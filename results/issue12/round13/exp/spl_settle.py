"""spl_settle.py EPS SEED ACTOR SCENS VARIANT...: on still-pad scenarios, the agent with descend radius 0.04 m and a
settle rule. VARIANT hold:V[:H] (no descent, above H m over the pad if given, while the horizontal speed relative to the pad exceeds V m/s), pred:T (descend
only while the drone's position T s ahead is inside the radius), none; /FIELD=V,... after it sets law fields."""
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "round12" / "exp"))  # common.py
from common import like, table
from tornadodrone.policy import Agent


class S(Agent):
    rule, value, above_m = "none", 0.0, -1.0

    def target(self, pos_m, raw_obs):
        t = super().target(pos_m, raw_obs)
        vrel = raw_obs[:, 12:14]
        if self.rule == "hold":
            hold = (np.linalg.norm(vrel, axis=1) > self.value) & (-raw_obs[:, 11] > self.above_m)
        elif self.rule == "pred":
            ahead = raw_obs[:, 9:11] + self.value * vrel  # pad relative to the drone T s ahead (still pad)
            hold = np.linalg.norm(ahead, axis=1) >= self.guidance.descend_radius_m
        else:
            return t
        t[hold, 2] = np.maximum(t[hold, 2], pos_m[hold, 2])
        return t


b = Agent.load(sys.argv[3])


def make(v):
    rule, _, rest = v.partition(":")
    rest, _, law = rest.partition("/")
    update = {"descend_radius_m": 0.04} | {k: float(x) for k, x in (f.split("=") for f in law.split(",") if f)}
    ag = like(S, b, b.guidance.model_copy(update=update))
    value, _, above = rest.partition(":")
    ag.rule, ag.value, ag.above_m = rule, float(value or 0), float(above or -1)
    return ag


table("variant", 10, sys.argv[4].split(","), sys.argv[5:], make, int(sys.argv[1]), int(sys.argv[2]))
