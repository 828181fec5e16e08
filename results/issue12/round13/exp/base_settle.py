"""base_settle.py EPS SEED SCENS VARIANT...: the crazyflie-pid baseline with the settle rule of spl_settle.py: VARIANT
V:H[:R] holds the height, above H m over its filtered pad, while its horizontal speed relative to that pad exceeds V
m/s (V 0: no hold); R sets its descend radius [m]. The scenarios' own settle_speed_mps is turned off.
(Its hold is settle_hold's; the law built it in round 13.)"""
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "round12" / "exp"))  # common.py
from common import scenario
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario


class S(EkfPidBaseline):
    vmax, above_m = 0.0, 0.3

    def targets(self, m, active=None):
        t = super().targets(m, active)
        if self.vmax > 0:
            vrel = m.drone_vel[:, :2] - self.pad_estimate[:, 3:5]
            height = m.drone_pos[:, 2] - self.pad_estimate[:, 2]
            hold = (np.linalg.norm(vrel, axis=1) > self.vmax) & (height > self.above_m)
            t[hold, 2] = np.maximum(t[hold, 2], m.drone_pos[hold, 2])
        return t


eps, seed, names = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3].split(",")
print("variant".ljust(12), " ".join(f"{s:>15s}" for s in names))
for v in sys.argv[4:]:
    parts = v.split(":")
    cells = []
    for name in names:
        p = scenario(name)
        update = {"settle_speed_mps": None}  # the scenarios' own settle off: only this script's hold
        if len(parts) >= 3:
            update["descend_radius_m"] = float(parts[2])
        cfg = p.baseline.model_copy(update=update)

        def make(n, dt, cfg=cfg):
            c = S(n, dt, cfg)
            c.vmax, c.above_m = float(parts[0]), float(parts[1])
            return c
        s = run_scenario(p, make, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
    print(v.ljust(12), " ".join(f"{c:>15s}" for c in cells), flush=True)
