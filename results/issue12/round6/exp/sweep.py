"""sweep.py EPISODES SEED ACTOR SCEN,SCEN k=v,k=v ...: agent with guidance overrides per scenario."""
import sys, time
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, actor, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
profiles = [load_profile(resolve_profile(s, "scenarios")) for s in scen]
print("variant".ljust(60), " ".join(f"{s:>15s}" for s in scen), flush=True)
for var in sys.argv[5:]:
    ag = Agent.load(actor)
    upd = {} if var == "-" else {k: float(v) for k, v in (kv.split("=") for kv in var.split(","))}
    ag.guidance = ag.guidance.model_copy(update=upd)
    cells, t = [], time.time()
    for p in profiles:
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
    print(var.ljust(60), " ".join(f"{c:>15s}" for c in cells), f"{time.time()-t:.0f}s", flush=True)
