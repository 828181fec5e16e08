"""cmp.py EPS SEED [ACTOR]: agent against baseline on crazyflie-pid, every table scenario, offsets to 0.01 cm."""
import sys

sys.path.insert(0, "scripts")
from results_table import TABLE_SCENARIOS  # noqa: E402

from tornadodrone.ekf import EkfPidBaseline  # noqa: E402
from tornadodrone.evaluation.runner import run_scenario  # noqa: E402
from tornadodrone.policy import BUNDLED_POLICY, Agent  # noqa: E402
from tornadodrone.profiles import load_profile, resolve_profile, with_controller  # noqa: E402

eps, seed = int(sys.argv[1]), int(sys.argv[2])
agent = Agent.load(sys.argv[3] if len(sys.argv) > 3 else BUNDLED_POLICY)
closer = 0
print("| scenario | agent | baseline | closer |\n|---|---|---|---|")
for name in TABLE_SCENARIOS:
    p = with_controller(load_profile(resolve_profile(name, "scenarios")), "crazyflie-pid")
    a = run_scenario(agent.fit(p), lambda n, dt: agent, eps, seed).summary
    b = run_scenario(p, lambda n, dt, p=p: EkfPidBaseline(n, dt, p.baseline), eps, seed).summary
    oa, ob = a["precision_cm"]["mean"], b["precision_cm"]["mean"]
    closer += oa < ob
    print(f"| {p.name} | {100 * a['success_rate']:.1f} % · {oa:.2f} cm | {100 * b['success_rate']:.1f} % · {ob:.2f} cm "
          f"| {'agent' if oa < ob else 'baseline'} |", flush=True)
print(f"agent closer on {closer} of {len(TABLE_SCENARIOS)}")
