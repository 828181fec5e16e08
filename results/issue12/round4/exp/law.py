"""Law-only controllers on a scenario: obs-fed (agent's inputs) vs KF-fed (baseline's), 0.45 s lookahead."""
import sys, numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.env.action import action_target
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import BUNDLED_POLICY, Agent
from tornadodrone.profiles import load_profile, resolve_profile, with_controller, GuidanceConfig

g = GuidanceConfig(lookahead_s=0.45, max_step_m=0.3, approach_height_m=0.35, descend_radius_m=0.25, descend_step_m=0.15, final_height_m=0.08)
class Law:
    name = "law"
    def reset(self, mask, m): pass
    def describe(self): return {"name": "law"}
    def targets(self, m, active=None):
        return action_target(m.drone_pos, np.zeros_like(m.drone_pos), 0.1, "residual", m.raw_obs, g)
eps, seed = int(sys.argv[1]), int(sys.argv[2])
agent = Agent.load(BUNDLED_POLICY)
for scen in sys.argv[3].split(","):
    for pv in ("mocap", "truth"):
        prof = with_controller(load_profile(resolve_profile(scen, "scenarios")), "crazyflie-pid")
        prof = prof.model_copy(update={"env": prof.env.model_copy(update={"realism": prof.env.realism.model_copy(update={"pad_velocity": pv})})})
        bcfg = prof.baseline.model_copy(update={k: getattr(g, k) for k in g.model_fields})
        for who, mk, p in [("law-obs", lambda n, dt: Law(), prof), ("law-kf", lambda n, dt: EkfPidBaseline(n, dt, bcfg), prof),
                        ("agent", lambda n, dt: agent, agent.fit(prof)), ("baseline", lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), prof)]:
            if pv == "truth" and who in ("law-kf", "baseline"): continue
            s = run_scenario(p, mk, eps, seed).summary
            print(f"{scen:6s} pv={pv:5s} {who:9s} succ {s['success_rate']:.3f} off {s['precision_cm']['mean']:.2f}", flush=True)
