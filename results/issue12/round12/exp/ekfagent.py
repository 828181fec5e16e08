"""ekfagent.py EPS SEED ACTOR SCENS VARIANT...: the agent with its law fed by the baseline's pad Kalman filter
instead of the observation's measured pad and mocap velocity. VARIANT 'ekf=0|1,xy=F,z=F,FIELD=V'."""
import sys
import numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.env.action import guidance_target, residual_xy_fraction, residual_z_fraction
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile, with_controller
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
class E(Agent):
    use_ekf, fxy, fz, bcfg = 1, 1.0, 1.0, None
    def reset(self, mask, m):
        if not hasattr(self, "kf") or self.kf.n != len(mask):
            self.kf = EkfPidBaseline(len(mask), 1 / self.policy_hz, self.bcfg)
        self.kf.reset(mask, m)
    def targets(self, m, active=None):
        self.kf.targets(m, active)
        a = np.clip(np.array(self.act(self.observe(m.raw_obs)), dtype=float), -1, 1)
        a[:, :2] *= self.fxy; a[:, 2] *= self.fz
        if not self.use_ekf:
            return self.action_target(m.drone_pos, a, m.raw_obs)
        est = self.kf.pad_estimate
        base = guidance_target(m.drone_pos, est[:, :3], est[:, 3:], self.guidance)
        sp = np.linalg.norm(est[:, 3:5], axis=1)
        f = np.column_stack([residual_xy_fraction(sp, self.guidance)] * 2 + [residual_z_fraction(sp, self.guidance)])
        return base + f * self.action_scale_m * a
profiles = [with_controller(load_profile(resolve_profile(s, "scenarios")), "crazyflie-pid") for s in scen]
print("variant".ljust(28), " ".join(f"{s:>15s}" for s in scen), "   mean", flush=True)
b = Agent.load(actor)
for var in sys.argv[5:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    ekf, fxy, fz = int(kv.pop("ekf", 1)), float(kv.pop("xy", 1)), float(kv.pop("z", 1))
    acc = float(kv.pop("acc", 1.0))
    g = b.guidance.model_copy(update={k: float(v) for k, v in kv.items()})
    ag = E(b.actor, b.source, b.action_scale_m, b.policy_hz, b.observation, b.observation_layout, b.action_mode, g)
    ag.use_ekf, ag.fxy, ag.fz = ekf, fxy, fz
    cells, tot = [], [0, 0]
    for p in profiles:
        ag.bcfg = p.baseline.model_copy(update={"accel_noise_mps2": acc})
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
        tot[0] += s['success_rate']; tot[1] += s['precision_cm']['mean']
    print(var.ljust(28), " ".join(f"{c:>15s}" for c in cells), f"{100*tot[0]/len(scen):5.1f}% {tot[1]/len(scen):4.2f}", flush=True)
