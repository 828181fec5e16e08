import sys, numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios, GuidanceConfig
g = GuidanceConfig(lookahead_s=0.45, max_step_m=0.3, approach_height_m=0.35, descend_radius_m=0.25, descend_step_m=0.15, final_height_m=0.08)
def law(drone, pad_pos, pad_vel, g, mode):
    pad = pad_pos + g.lookahead_s * pad_vel
    dist_xy = np.linalg.norm(pad[:, :2] - drone[:, :2], axis=1)
    if mode == "current": dist_xy = np.minimum(dist_xy, np.linalg.norm(pad_pos[:, :2] - drone[:, :2], axis=1))
    radius = g.descend_radius_m
    if mode == "speed": radius = g.descend_radius_m + g.lookahead_s * np.linalg.norm(pad_vel[:, :2], axis=1)
    height = drone[:, 2] - pad_pos[:, 2]; pad_z = pad_pos[:, 2]
    descend_z = np.where(height < g.final_height_m, pad_z - 0.05, drone[:, 2] - g.descend_step_m)
    z = np.where(dist_xy < radius, descend_z, pad_z + g.approach_height_m)
    target = np.column_stack([pad[:, :2], z]); step = target - drone
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    return drone + step * np.minimum(1.0, g.max_step_m / np.maximum(norm, 1e-9))
class Law:
    name = "law"
    def __init__(s, mode): s.mode = mode
    def reset(self, mask, m): pass
    def describe(self): return {"name": "law"}
    def targets(self, m, active=None):
        r = m.raw_obs; pos = m.drone_pos
        return law(pos, pos + r[:, 9:12], r[:, 12:15] + r[:, 3:6], g, self.mode)
def variant(scen, name, **env):
    d = load_profile(resolve_scenarios(scen)[0]).model_dump(mode="json", exclude_unset=True)
    for path, v in env.items():
        node = d["env"]; keys = path.split("__")
        for k in keys[:-1]: node = node.setdefault(k, {})
        node[keys[-1]] = v
    d["name"] = name
    return parse_profile(d)

if __name__ == "__main__":
    eps = int(sys.argv[1])
    cases = [variant("lmpl", "fast", pad__max_axis_speed_mps=0.6, pad__speed_mps=[0.3, 0.6]), load_profile(resolve_scenarios("lmpl")[0]), load_profile(resolve_scenarios("spl")[0]), load_profile(resolve_scenarios("chase")[0])]
    for p in cases:
        for mode in sys.argv[2].split(","):
            s = run_scenario(p, lambda n, dt: Law(mode), eps, 7).summary
            print(p.name, mode, round(s["success_rate"], 3), round(s["precision_cm"]["mean"], 2), s["outcomes"], flush=True)
