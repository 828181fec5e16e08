import sys, numpy as np
from tornadodrone.env.world import World
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios
eps, seed, who = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
d = load_profile(resolve_scenarios("lmpl")[0]).model_dump(mode="json", exclude_unset=True)
d["env"].setdefault("pad", {}).update(max_axis_speed_mps=0.6, speed_mps=[0.3, 0.6]); d["name"] = "LMPL-fast-0.6"
p = parse_profile(d)
rec = []
class W(World):
    k = 0
    def step(self, target):
        super().step(target); W.k += 1
        if W.k % 10 == 0: rec.append((self.pos.copy(), self.pad.pos.copy(), self.pad.vel.copy(), np.asarray(target).copy()))
box = {}
def mk(cfg, n): box["w"] = W(cfg, n=n); return box["w"]
ag = Agent.load(who); r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed, make_world=mk)
e = r.episodes; bad = np.where(e.outcome == "timeout")[0]; good = np.where(e.outcome == "success")[0]
pos = np.array([x[0] for x in rec]); pad = np.array([x[1] for x in rec]); vel = np.array([x[2] for x in rec]); tgt = np.array([x[3] for x in rec])
sp = np.linalg.norm(vel[:, :, :2], axis=2)
print("steps", len(rec))
print("mean pad speed: timeouts", sp[:50, bad].mean(), "success", sp[:50, good].mean())
for i in bad[:4]:
    print("ep", i)
    for t in range(0, min(len(rec), 200), 10):
        rel = pos[t, i] - pad[t, i]
        print(f"  t{t:4d} h {rel[2]:+.2f} dxy {np.linalg.norm(rel[:2]):.2f} padv ({vel[t,i,0]:+.2f},{vel[t,i,1]:+.2f}) sp {sp[t,i]:.2f} tgt-pad h {tgt[t,i,2]-pad[t,i,2]:+.2f} dxy {np.linalg.norm(tgt[t,i,:2]-pad[t,i,:2]):.2f}")
