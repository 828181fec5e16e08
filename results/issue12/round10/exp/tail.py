"""tail.py EPS SEED SCEN: the bundled agent's landings beyond 5 cm; did the pad turn in the last second?"""
import sys, tempfile
from pathlib import Path
import numpy as np
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent, BUNDLED_POLICY
from tornadodrone.profiles import load_profile, resolve_profile, parse_profile
eps, seed, scen = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
d = load_profile(resolve_profile(scen, "scenarios")).model_dump(mode="json")
d["evaluation"]["trace_every"] = 1
p = parse_profile(d, scen)
ag = Agent.load(BUNDLED_POLICY)
out = Path(tempfile.mkdtemp())
r = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed, out)
e = r.episodes
tr = np.load(next(out.rglob("traces.npz")))
print(list(tr.keys()), tr["pad_pos"].shape)
t = tr["t_s"]; act = tr["active"]
for i, row in e.iterrows():
    on = act[:, i] if act.shape[1] == len(e) else act[i]
    pp = tr["pad_pos"][:, i] if tr["pad_pos"].shape[1] == len(e) else tr["pad_pos"][i]
    dp = tr["drone_pos"][:, i] if tr["drone_pos"].shape[1] == len(e) else tr["drone_pos"][i]
    k = np.flatnonzero(on)
    last = k[-1]
    dt = t[1] - t[0]
    w = int(1.0 / dt)
    v = np.diff(pp[k[max(0, len(k) - w - 1):], :2], axis=0) / dt
    turn = np.degrees(np.abs(np.arctan2(v[-1, 1], v[-1, 0]) - np.arctan2(v[0, 1], v[0, 0])))
    turn = min(turn, 360 - turn)
    flag = row.touchdown_offset_cm > 5
    if flag or i < 5:
        print(f"ep {i:3d} off {row.touchdown_offset_cm:5.2f} speed {np.linalg.norm(v[-1]):.2f} turn_last_1s {turn:5.1f} t {row.time_to_land_s:.2f} {'<-- tail' if flag else ''}")
big = e.touchdown_offset_cm > 5
print("tail", big.mean())
