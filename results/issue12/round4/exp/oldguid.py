"""oldguid.py ACTOR k:v0 ... : the actor flown with a modified guidance (fast-pad branch), fast + chase + lmpl + cmpl."""
import sys; sys.path.insert(0, "/work/exp")
from lawfast import variant
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_scenarios
base = Agent.load(sys.argv[1])
cases = [variant("lmpl", "fast", pad__max_axis_speed_mps=0.6, pad__speed_mps=[0.3, 0.6])] + [load_profile(resolve_scenarios(s)[0]) for s in ("lmpl", "cmpl", "chase", "chase-wd-8500")]
for a in sys.argv[2:]:
    k, v0 = map(float, a.split(":"))
    ag = Agent(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode,
               base.guidance.model_copy(update={"descend_radius_speed_s": k, "descend_radius_speed_above_mps": v0}))
    out = []
    for p in cases:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, 100, 7).summary
        out.append(f"{p.name} {s['success_rate']:.2f} {s['precision_cm']['mean']:.2f}")
    print(k, v0, " | ".join(out), flush=True)
