"""baseline_fine.py: the re-tuned baseline's grid refined around its optimum (tune_baseline's score, seed 5)."""
import itertools
import sys

sys.path.insert(0, "scripts")
from tune_baseline import FAMILIES, score  # noqa: E402

from tornadodrone.profiles import load_profile, resolve_profile, with_controller  # noqa: E402

profiles = [with_controller(load_profile(resolve_profile(f, "scenarios")), "crazyflie-pid") for f in FAMILIES]
for la, rad, step in itertools.product((0.45, 0.55, 0.65), (0.05, 0.1, 0.15), (0.1, 0.15)):
    upd = {"lookahead_s": la, "descend_radius_m": rad, "descend_step_m": step, "descend_radius_speed_s": 0.45}
    s, off, per = score(profiles, upd, 60, 5)
    print(f"lookahead {la} radius {rad} step {step} radius per speed 0.45: success {s:.3f}, offset {off:.2f} cm, "
          f"per family {[round(p, 3) for p in per]}", flush=True)
