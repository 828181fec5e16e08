"""fastvar.py EPISODES SEED ACTOR VARIANT...: the unseen fast-pad case (LMPL at 0.3-0.6 m/s) with guidance variants."""
import sys
sys.path.insert(0, "/work/main/scripts")
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios
eps, seed, actor = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
d = load_profile(resolve_scenarios("lmpl")[0]).model_dump(mode="json", exclude_unset=True)
d["env"].setdefault("pad", {}).update(max_axis_speed_mps=0.6, speed_mps=[0.3, 0.6]); d["name"] = "LMPL-fast-0.6"
p = parse_profile(d)
base = Agent.load(actor)
for var in sys.argv[4:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    g = base.guidance.model_copy(update={k: (None if v == "none" else float(v)) for k, v in kv.items()})
    ag = Agent(base.actor, base.source, base.action_scale_m, base.policy_hz, base.observation, base.observation_layout, base.action_mode, g)
    r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed)
    s = r.summary; oc = r.episodes.outcome.value_counts().to_dict()
    print(f"{var:50s} {100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f} cm {oc}", flush=True)
