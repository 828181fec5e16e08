"""baseline_k.py: the re-tuned baseline with the agent's speed term and lookaheads (tune_baseline's score)."""
import itertools
import sys

sys.path.insert(0, "scripts")
from tune_baseline import FAMILIES, score  # noqa: E402

from tornadodrone.profiles import load_profile, resolve_profile, with_controller  # noqa: E402

profiles = [with_controller(load_profile(resolve_profile(f, "scenarios")), "crazyflie-pid") for f in FAMILIES]
for la, k in itertools.product((0.5, 0.55, 0.6), (0.2, 0.3, 0.45, 0.6)):
    upd = {"lookahead_s": la, "descend_radius_m": 0.1, "descend_step_m": 0.15, "descend_radius_speed_s": k}
    s, off, per = score(profiles, upd, 60, 5)
    print(f"lookahead {la} radius 0.1 step 0.15 radius per speed {k}: success {s:.3f}, offset {off:.2f} cm, "
          f"per family {[round(p, 3) for p in per]}", flush=True)
