"""axes.py EPISODES SEED SCEN,... : the bundled agent with its residual masked per axis (crazyflie-pid)."""
import sys
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import BUNDLED_POLICY, Agent
from tornadodrone.profiles import load_profile, resolve_profile
eps, seed = int(sys.argv[1]), int(sys.argv[2])
masks = {"full": [1, 1, 1], "z0": [1, 1, 0], "xy0": [0, 0, 1], "none": [0, 0, 0]}
for name in sys.argv[3].split(","):
    p = load_profile(resolve_profile(name, "scenarios"))
    cells = []
    for label, m in masks.items():
        ag = Agent.load(BUNDLED_POLICY)
        act = ag.actor.act
        ag.actor.act = lambda obs, act=act, m=np.array(m, np.float32): act(obs) * m
        s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
        cells.append(f"{label} {100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}cm")
    print(f"{p.name:14s} " + "  ".join(cells), flush=True)
