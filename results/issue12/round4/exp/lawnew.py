import sys, numpy as np
sys.path.insert(0, "/work/main/scripts")
from results_table import TABLE_SCENARIOS
from tornadodrone.env.action import action_target
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, resolve_profile, GuidanceConfig
g = GuidanceConfig(lookahead_s=0.5, max_step_m=0.3, approach_height_m=0.35, descend_radius_m=0.1, descend_radius_speed_s=0.45, descend_step_m=0.15, final_height_m=0.08)
class Law:
    name = "law"
    def reset(self, mask, m): pass
    def describe(self): return {}
    def targets(self, m, active=None):
        return action_target(m.drone_pos, np.zeros_like(m.drone_pos), 0.1, "residual", m.raw_obs, g)
for name in TABLE_SCENARIOS:
    p = load_profile(resolve_profile(name, "scenarios"))
    s = run_scenario(p, lambda n, dt: Law(), 100, 7).summary
    print(f"{p.name:14s} law-obs {100*s['success_rate']:6.1f}% {s['precision_cm']['mean']:5.2f}cm", flush=True)
