import sys, numpy as np
sys.path.insert(0, "/work/exp")
from lawfast import variant
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, resolve_scenarios
def law(drone, pad_pos, pad_vel, k, v0, la=0.45):
    pad = pad_pos + la * pad_vel
    dist_xy = np.linalg.norm(pad[:, :2] - drone[:, :2], axis=1)
    radius = 0.25 + k * np.maximum(0, np.linalg.norm(pad_vel[:, :2], axis=1) - v0)
    height = drone[:, 2] - pad_pos[:, 2]; pad_z = pad_pos[:, 2]
    descend_z = np.where(height < 0.08, pad_z - 0.05, drone[:, 2] - 0.15)
    z = np.where(dist_xy < radius, descend_z, pad_z + 0.35)
    target = np.column_stack([pad[:, :2], z]); step = target - drone
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    return drone + step * np.minimum(1.0, 0.3 / np.maximum(norm, 1e-9))
class Law:
    name = "law"
    def __init__(s, k, v0): s.k, s.v0 = k, v0
    def reset(self, mask, m): pass
    def describe(self): return {}
    def targets(self, m, active=None):
        r = m.raw_obs; pos = m.drone_pos
        return law(pos, pos + r[:, 9:12], r[:, 12:15] + r[:, 3:6], self.k, self.v0)
cases = [variant("lmpl", "fast", pad__max_axis_speed_mps=0.6, pad__speed_mps=[0.3, 0.6])] + [load_profile(resolve_scenarios(s)[0]) for s in ("lmpl", "cmpl", "chase")]
for k, v0 in [tuple(map(float, a.split(":"))) for a in sys.argv[1:]]:
    out = []
    for p in cases:
        s = run_scenario(p, lambda n, dt: Law(k, v0), 100, 7).summary
        out.append(f"{p.name} {s['success_rate']:.2f} {s['precision_cm']['mean']:.2f}")
    print(k, v0, " | ".join(out), flush=True)
