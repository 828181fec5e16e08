"""baseline_dla.py: the baseline with the descend check measured from the pad a short time ahead
(descend_lookahead_s) instead of from its aim point, on tune_baseline's score (spl/lmpl/cmpl/ctl,
60 episodes, seed 5, crazyflie-pid). Run from the repository root."""
import itertools
import sys

sys.path.insert(0, "scripts")
from tune_baseline import FAMILIES, score  # noqa: E402

from tornadodrone.profiles import load_profile, resolve_profile, with_controller  # noqa: E402

profiles = [with_controller(load_profile(resolve_profile(f, "scenarios")), "crazyflie-pid") for f in FAMILIES]
s, off, per = score(profiles, {}, 60, 5)
print(f"current (scenario profiles): success {s:.3f}, offset {off:.2f} cm, per family {[round(p, 3) for p in per]}",
      flush=True)
for la, rad, dla in itertools.product((0.45, 0.5, 0.55, 0.6), (0.07, 0.1, 0.15), (0.0, 0.05, 0.1, 0.2)):
    upd = {"lookahead_s": la, "descend_radius_m": rad, "descend_step_m": 0.15, "descend_radius_speed_s": 0.0,
           "descend_lookahead_s": dla}
    s, off, per = score(profiles, upd, 60, 5)
    print(f"lookahead {la} radius {rad} descend lookahead {dla}: success {s:.3f}, offset {off:.2f} cm, "
          f"per family {[round(p, 3) for p in per]}", flush=True)
