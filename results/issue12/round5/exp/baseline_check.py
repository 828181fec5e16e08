"""baseline_check.py EPISODES: lookahead 0.5 against 0.55 (radius 0.1, step 0.15, growth 0.45) on the tuning seed 5."""
import sys

sys.path.insert(0, "scripts")
from tune_baseline import FAMILIES, score  # noqa: E402

from tornadodrone.profiles import load_profile, resolve_profile, with_controller  # noqa: E402

eps = int(sys.argv[1])
profiles = [with_controller(load_profile(resolve_profile(f, "scenarios")), "crazyflie-pid") for f in FAMILIES]
for la in (0.5, 0.55):
    upd = {"lookahead_s": la, "descend_radius_m": 0.1, "descend_step_m": 0.15, "descend_radius_speed_s": 0.45}
    s, off, per = score(profiles, upd, eps, 5)
    print(f"lookahead {la}: success {s:.4f}, offset {off:.2f} cm, per family {[round(p, 4) for p in per]} "
          f"({eps} episodes per family, seed 5)", flush=True)
