"""The results table's `baseline, crazyflie-pid` column alone (scripts/results_table.py's cells), 500 episodes, seed 1."""
import sys
sys.path.insert(0, "scripts")
from results_table import TABLE_SCENARIOS, cell
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, resolve_profile, with_controller
for name in TABLE_SCENARIOS:
    p = with_controller(load_profile(resolve_profile(name, "scenarios")), "crazyflie-pid")
    s = run_scenario(p, lambda n, dt: EkfPidBaseline(n, dt, p.baseline), 500, 1).summary
    print(f"| {p.name} | {cell(s)} | {s['precision_cm']['mean']:.2f} cm, push {p.baseline.final_push_m}", flush=True)
