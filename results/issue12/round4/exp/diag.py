import sys, numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import BUNDLED_POLICY, Agent
from tornadodrone.profiles import load_profile, resolve_profile, with_controller
agent = Agent.load(sys.argv[3] if len(sys.argv) > 3 else BUNDLED_POLICY)
eps, scen = int(sys.argv[1]), sys.argv[2]
def upd(prof, **kw):
    return prof.model_copy(update={"env": prof.env.model_copy(update={"realism": prof.env.realism.model_copy(update=kw)})})
base = with_controller(load_profile(resolve_profile(scen, "scenarios")), "crazyflie-pid")
for label, kw in [("full", {}), ("no-noise", dict(mocap_noise_m=0.0, velocity_noise_mps=0.0)), ("no-mass", dict(mass_rand=0.0, motor_rand=0.0))]:
    prof = upd(base, **kw)
    for who in ("agent", "baseline"):
        if who == "agent":
            r = run_scenario(agent.fit(prof), lambda n, dt: agent, eps, 7)
        else:
            r = run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), eps, 7)
        s = r.summary
        print(label, who, {k: (v if not isinstance(v, dict) else {kk: round(vv, 3) for kk, vv in v.items() if isinstance(vv, float)}) for k, v in s.items() if k in ("success_rate", "precision_cm", "landing_time_s", "time_to_land_s")}, flush=True)
print(list(s.keys()))
