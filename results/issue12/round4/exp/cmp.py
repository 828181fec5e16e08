"""cmp.py EPISODES SEED ACTOR... [--no-baseline] [SCEN,SCEN,...]: agent per scenario (crazyflie-pid), baseline once.

An argument with a comma picks the scenarios (default: the results table's ten)."""
import sys, sys as _s
_s.path.insert(0, "/work/main/scripts")
from results_table import TABLE_SCENARIOS
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed = int(sys.argv[1]), int(sys.argv[2])
actors = [a for a in sys.argv[3:] if not a.startswith("--") and "," not in a]
picked = [a.upper().split(",") for a in sys.argv[3:] if "," in a]
scen = [s for s in TABLE_SCENARIOS if not picked or s.upper() in picked[0]]
hdr = f"{'scenario':14s} " + " ".join(f"{a.split('/')[-3][-1]+a.split('/')[-1][:12]:>18s}" for a in actors) + "          baseline"
print(hdr, flush=True)
agents = [Agent.load(a) for a in actors]
tot = [[0, 0] for _ in actors]
for name in scen:
    p = load_profile(resolve_profile(name, "scenarios"))
    cells = []
    for i, ag in enumerate(agents):
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{100*s['success_rate']:6.1f}% {s['precision_cm']['mean']:5.2f}cm")
        tot[i][0] += s['success_rate']; tot[i][1] += s['precision_cm']['mean']
    if "--no-baseline" not in _s.argv:
        b = run_scenario(p, lambda n, dt: EkfPidBaseline(n, dt, p.baseline), eps, seed).summary
        cells.append(f"{100*b['success_rate']:6.1f}% {b['precision_cm']['mean']:5.2f}cm")
    print(f"{p.name:14s} " + " ".join(f"{c:>18s}" for c in cells), flush=True)
print("mean           " + " ".join(f"{100*t[0]/len(scen):6.1f}% {t[1]/len(scen):5.2f}cm".rjust(18) for t in tot))
