"""settle_own.py EPS SEED ACTOR|base SCENS VARIANT...: the settle rule judged on the drone's own horizontal speed
instead of its speed relative to the pad (over a still pad the pad's estimated velocity is only noise).
VARIANT rel|own[:FIELD=V,...] (rel: as built; own: the drone's speed) with guidance / baseline fields set."""
import sys
from pathlib import Path
import numpy as np
import tornadodrone.env.action as action
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "round12" / "exp"))  # common.py
from common import like, scenario
from tornadodrone.ekf import EkfPidBaseline
import tornadodrone.ekf.baseline as baseline_mod
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent

_built = action.settle_hold
mode = ["rel"]


def settle_hold(target_m, drone_pos_m, drone_vel_mps, pad_pos_m, pad_vel_mps, g):
    if mode[0] == "rel":
        return _built(target_m, drone_pos_m, drone_vel_mps, pad_pos_m, pad_vel_mps, g)
    # the same rule with the pad's velocity taken as 0 for the swing test only
    still = np.linalg.norm(pad_vel_mps[:, :2], axis=1) <= g.settle_still_below_mps
    pad_zero = np.where(still[:, None], 0.0, pad_vel_mps)
    return _built(target_m, drone_pos_m, drone_vel_mps - pad_vel_mps + pad_zero, pad_pos_m, pad_vel_mps, g)


action.settle_hold = settle_hold
baseline_mod.settle_hold = settle_hold
eps, seed, who, names = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
b = None if who == "base" else Agent.load(who)
print("variant".ljust(30), " ".join(f"{s:>15s}" for s in names), "   mean")
for v in sys.argv[5:]:
    m, _, rest = v.partition(":")
    upd = {k: (None if x == "none" else float(x)) for k, x in (f.split("=") for f in rest.split(",") if f)}
    mode[0] = m
    cells, tot = [], 0.0
    for name in names:
        p = scenario(name)
        if b is None:
            cfg = p.baseline.model_copy(update=upd)
            s = run_scenario(p, lambda n, dt, cfg=cfg: EkfPidBaseline(n, dt, cfg), eps, seed).summary
        else:
            ag = like(Agent, b, b.guidance.model_copy(update=upd))
            s = run_scenario(ag.fit(p), lambda n, dt, ag=ag: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
        tot += s["precision_cm"]["mean"]
    print(v.ljust(30), " ".join(f"{c:>15s}" for c in cells), f"{tot/len(names):6.3f}", flush=True)
