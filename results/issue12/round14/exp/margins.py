"""margins.py EPS SEED... : the bundle against the baseline on SPL and CHASE (its two thinnest margins) on other
evaluation seeds, with each difference's standard error (agent minus baseline, cm)."""
import math
import sys

from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import BUNDLED_POLICY, Agent
from tornadodrone.profiles import load_profile, resolve_profile, with_controller

eps, seeds = int(sys.argv[1]), [int(s) for s in sys.argv[2:]]
agent = Agent.load(BUNDLED_POLICY)
for seed in seeds:
    for name in ("spl", "chase"):
        p = with_controller(load_profile(resolve_profile(name, "scenarios")), "crazyflie-pid")
        a = run_scenario(agent.fit(p), lambda n, dt: agent, eps, seed).summary
        b = run_scenario(p, lambda n, dt, p=p: EkfPidBaseline(n, dt, p.baseline), eps, seed).summary
        (ma, sa), (mb, sb) = ((s["precision_cm"]["mean"], s["precision_cm"]["std"]) for s in (a, b))
        se = math.sqrt(sa**2 / (a["success_rate"] * eps) + sb**2 / (b["success_rate"] * eps))
        print(f"seed {seed} {p.name:6s} agent {100 * a['success_rate']:5.1f} % {ma:.3f} cm | baseline "
              f"{100 * b['success_rate']:5.1f} % {mb:.3f} cm | difference {ma - mb:+.3f} ± {se:.3f} cm", flush=True)
