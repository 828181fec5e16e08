"""base_settle_rule.py EPS SEED SCENS V...: the crazyflie-pid baseline with settle_speed_mps V (none: off) on each
scenario; mean success and mean touchdown offset to three decimals (the baseline tune's rule: highest mean success,
then the smallest mean offset). With FLOOR=1 in the environment the rule holds the height only down to the approach
height (a drone higher up may come down to it while it crosses): baseline_settle_floor_seed7.txt."""
import os
import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "round12" / "exp"))  # common.py
from common import scenario
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
import numpy as np
import tornadodrone.ekf.baseline as baseline_mod
from tornadodrone.env.action import settle_hold as _settle_hold


def settle_floor(target_m, drone_pos_m, drone_vel_mps, pad_pos_m, pad_vel_mps, g):
    """settle_hold, but where it holds, no higher than the approach height above the pad."""
    held = _settle_hold(target_m, drone_pos_m, drone_vel_mps, pad_pos_m, pad_vel_mps, g)
    raised = held[:, 2] > target_m[:, 2]
    floor_z = np.minimum(drone_pos_m[:, 2], pad_pos_m[:, 2] + g.approach_height_m)
    out = target_m.copy()
    out[raised, 2] = np.maximum(target_m[raised, 2], floor_z[raised])
    return out


if os.environ.get("FLOOR") == "1":
    baseline_mod.settle_hold = settle_floor

eps, seed, names = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3].split(",")
print("settle".ljust(7), " ".join(f"{s:>15s}" for s in names), "  mean success, offset")
for v in sys.argv[4:]:
    cells, rates, offsets = [], [], []
    for name in names:
        p = scenario(name)
        cfg = p.baseline.model_copy(update={"settle_speed_mps": None if v == "none" else float(v)})
        s = run_scenario(p, lambda n, dt, cfg=cfg: EkfPidBaseline(n, dt, cfg), eps, seed).summary
        rates.append(s["success_rate"]); offsets.append(s["precision_cm"]["mean"])
        cells.append(f"{100*rates[-1]:5.1f}% {offsets[-1]:5.3f}")
    print(v.ljust(7), " ".join(f"{c:>15s}" for c in cells), f"  {sum(rates)/len(rates):.4f} {sum(offsets)/len(offsets):.4f}",
          flush=True)
