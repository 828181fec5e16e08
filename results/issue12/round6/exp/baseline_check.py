"""baseline_check.py EPISODES: the best descend-lookahead baselines of baseline_dla.py against the current one,
on the tuning seed 5, tune_baseline's four families and chase. Run from the repository root."""
import sys

sys.path.insert(0, "scripts")
from tune_baseline import FAMILIES, score  # noqa: E402

from tornadodrone.profiles import load_profile, resolve_profile, with_controller  # noqa: E402

eps = int(sys.argv[1])
profiles = [with_controller(load_profile(resolve_profile(f, "scenarios")), "crazyflie-pid")
            for f in (*FAMILIES, "chase")]
CANDIDATES = {
    "current (lookahead 0.5, radius 0.1 + 0.45 s x speed, aim point)": {},
    "lookahead 0.55 radius 0.1 descend lookahead 0.1": {"lookahead_s": 0.55, "descend_radius_speed_s": 0.0,
                                                        "descend_lookahead_s": 0.1},
    "lookahead 0.55 radius 0.1 descend lookahead 0.05": {"lookahead_s": 0.55, "descend_radius_speed_s": 0.0,
                                                         "descend_lookahead_s": 0.05},
    "lookahead 0.5 radius 0.1 descend lookahead 0.05": {"lookahead_s": 0.5, "descend_radius_speed_s": 0.0,
                                                        "descend_lookahead_s": 0.05},
    "lookahead 0.55 radius 0.1 descend lookahead 0.0": {"lookahead_s": 0.55, "descend_radius_speed_s": 0.0,
                                                        "descend_lookahead_s": 0.0},
}
for name, upd in CANDIDATES.items():
    s, off, per = score(profiles[:4], upd, eps, 5)
    c, c_off, _ = score(profiles[4:], upd, eps, 5)
    print(f"{name}: success {s:.4f}, offset {off:.2f} cm, per family {[round(p, 4) for p in per]}; "
          f"chase {c:.4f} at {c_off:.2f} cm ({eps} episodes each, seed 5)", flush=True)
