"""Agent vs baseline on unseen variants: `python scripts/unseen_conditions.py ACTOR EPISODES SEED`.

Each case is a paper scenario with one field changed (a faster pad, a steeper pad tilt, another
impeller placement or speed, a wider mass spread, longer delays); one line per case with the
agent's and the baseline's success and mean touchdown offset.
"""

import sys
import time

from tornadodrone.ekf.baseline import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy.agent import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios

actor, eps, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
agent = Agent.load(actor)


def variant(scen, name, **env):
    """``scen`` with ``env`` fields set (``a__b`` is ``env.a.b``), named ``name``."""
    d = load_profile(resolve_scenarios(scen)[0]).model_dump(mode="json", exclude_unset=True)
    for path, v in env.items():
        node = d["env"]
        keys = path.split("__")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = v
    d["name"] = name
    return parse_profile(d)


cases = [
    variant("lmpl", "LMPL-fast-0.6", pad__max_axis_speed_mps=0.6, pad__speed_mps=[0.3, 0.6]),
    variant("lmpl", "LMPL-fast-0.8", pad__max_axis_speed_mps=0.8, pad__speed_mps=[0.4, 0.8]),
    variant("ctl", "CTL-tilt-15", pad__tilt_max_deg=15.0),
    variant("spl-wd-8500", "SPL-WD-8500-az90", wind__impeller__azimuth_deg=90.0),
    variant("lmpl-wd-8500", "LMPL-WD-8500-off0.5", wind__impeller__offset_m=0.5),
    variant("lmpl", "LMPL-mass-25%", realism__mass_rand=0.25),
    variant("lmpl", "LMPL-delay-30ms", realism__latency_s=0.03, realism__command_latency_s=0.015),
    variant("spl-wd-8500", "SPL-WD-11000", wind__impeller__rpm=11000.0),
    variant("lmpl-wd-8500", "LMPL-WD-11000", wind__impeller__rpm=11000.0),
]
for p in cases:
    t = time.time()
    a = run_scenario(agent.fit(p), lambda n, dt: agent, eps, seed).summary
    b = run_scenario(p, lambda n, dt, p=p: EkfPidBaseline(n, dt, p.baseline), eps, seed).summary
    cells = [
        f"{who} {r['success_rate']:.3f} {r['precision_cm']['mean']:5.2f} cm"
        for who, r in (("agent", a), ("baseline", b))
    ]
    print(f"{p.name:22s} {cells[0]} | {cells[1]} ({time.time() - t:.0f}s)", flush=True)
