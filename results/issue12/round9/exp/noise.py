"""noise.py EPS SEED who VARIANT...: SPL offsets of baseline/agent with realism fields changed ('k=v,k=v')."""
import sys, time, numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, who = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
p0 = load_profile(resolve_profile("spl", "scenarios"))
for var in sys.argv[4:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    real = p0.env.realism.model_copy(update={k: (type(getattr(p0.env.realism, k))(v)) for k, v in kv.items()})
    p = p0.model_copy(update={"env": p0.env.model_copy(update={"realism": real})})
    t = time.time()
    if who == "baseline":
        r = run_scenario(p, lambda n, dt: EkfPidBaseline(n, dt, p.baseline), eps, seed)
    else:
        ag = Agent.load(who); r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed)
    s = r.summary
    print(f"{var:40s} {100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:.2f} cm  ({time.time()-t:.0f}s)", flush=True)
