"""bvar.py EPS SEED SCENS VARIANT...: baseline success/offset with baseline fields changed ('k=v,...')."""
import sys, numpy as np
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3].split(",")
ps = [load_profile(resolve_profile(s, "scenarios")) for s in scen]
for var in sys.argv[4:]:
    kv = dict(x.split("=") for x in var.split(",") if "=" in x)
    cells = []
    for p in ps:
        b = p.baseline.model_copy(update={k: (None if v == "none" else float(v)) for k, v in kv.items()})
        s = run_scenario(p, lambda n, dt: EkfPidBaseline(n, dt, b), eps, seed).summary
        cells.append(f"{p.name} {100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:.2f}")
    print(f"{var:50s}", " | ".join(cells), flush=True)
