"""seeds.py EPISODES SEED OUT.csv [--controllers dsl,crazyflie-pid] ACTOR...: each actor on the results table's
scenarios, on each controller (default: crazyflie-pid, the one the success bars are set on).

Writes one row per (actor, controller, scenario): success rate and touchdown offset mean [cm]; then
prints per scenario the mean ± std across the actors. Run from the repository root."""
import sys

import pandas as pd

sys.path.insert(0, "scripts")
from results_table import CONTROLLERS, TABLE_SCENARIOS  # noqa: E402

from tornadodrone.evaluation.runner import run_scenario  # noqa: E402
from tornadodrone.policy import Agent  # noqa: E402
from tornadodrone.profiles import load_profile, resolve_profile, with_controller  # noqa: E402

eps, seed, out, actors = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4:]
controllers = ("crazyflie-pid",)
if actors[0] == "--controllers":
    controllers, actors = tuple(actors[1].split(",")), actors[2:]
assert set(controllers) <= set(CONTROLLERS), controllers
rows = []
for path in actors:
    agent = Agent.load(path)
    for ctl in controllers:
        for name in TABLE_SCENARIOS:
            prof = agent.fit(with_controller(load_profile(resolve_profile(name, "scenarios")), ctl))
            s = run_scenario(prof, lambda n, dt: agent, eps, seed).summary
            rows.append({"actor": path, "controller": ctl, "scenario": prof.name, "success": s["success_rate"],
                         "offset_cm": s["precision_cm"]["mean"]})
            print(path, ctl, prof.name, f"{100 * s['success_rate']:.1f} %", f"{s['precision_cm']['mean']:.2f} cm",
                  flush=True)
df = pd.DataFrame(rows)
df.to_csv(out, index=False)
agg = df.groupby(["controller", "scenario"], sort=False).agg(
    success_mean=("success", "mean"), success_std=("success", "std"), success_min=("success", "min"),
    offset_mean=("offset_cm", "mean"), offset_std=("offset_cm", "std"))
print(agg.to_string(float_format=lambda v: f"{v:.4f}"))
