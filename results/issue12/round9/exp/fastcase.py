"""fastcase.py EPS SEED ACTOR...: the unseen fast-pad case (LMPL at 0.3-0.6 m/s) and a faster one (0.4-0.8 m/s)."""
import sys
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios
eps, seed = int(sys.argv[1]), int(sys.argv[2])
def variant(lo, hi):
    d = load_profile(resolve_scenarios("lmpl")[0]).model_dump(mode="json", exclude_unset=True)
    d["env"].setdefault("pad", {}).update({"max_axis_speed_mps": hi, "speed_mps": [lo, hi]})
    d["name"] = f"LMPL-fast-{hi}"
    return parse_profile(d)
for actor in sys.argv[3:]:
    ag = Agent.load(actor)
    cells = []
    for p in (variant(0.3, 0.6), variant(0.4, 0.8)):
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{p.name} {100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:.2f} cm")
    print(actor[-40:], " | ".join(cells), flush=True)
