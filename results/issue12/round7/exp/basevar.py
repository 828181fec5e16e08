"""basevar.py EPISODES SEED SCENS VARIANT...: the baseline with FIELD=V updates ('base' = profile's)."""
import sys
import numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3].split(",")
profiles = [load_profile(resolve_profile(s, "scenarios")) for s in scen]
print("variant".ljust(28), " ".join(f"{s:>15s}" for s in scen), "   mean", flush=True)
for var in sys.argv[4:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    cells = []; tot = [0, 0]
    for p in profiles:
        b = p.baseline.model_copy(update={k: (None if v == "none" else float(v)) for k, v in kv.items()})
        s = run_scenario(p, lambda n, dt, b=b: EkfPidBaseline(n, dt, b), eps, seed).summary
        cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
        tot[0] += s['success_rate']; tot[1] += s['precision_cm']['mean']
    print(var.ljust(28), " ".join(f"{c:>15s}" for c in cells), f"{100*tot[0]/len(scen):5.1f}% {tot[1]/len(scen):4.2f}", flush=True)
