"""What round 12's table scripts share: scenarios by name, an Agent subclass built from a file, the printed table."""
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_profile, with_controller

FAST_PADS_MPS = {"fast6": (0.3, 0.6), "fast8": (0.4, 0.8)}  # LMPL with pad speeds drawn from this range


def scenario(name):
    """A table scenario, or fast6 / fast8, on crazyflie-pid."""
    if name in FAST_PADS_MPS:
        lo, hi = FAST_PADS_MPS[name]
        d = load_profile(resolve_profile("lmpl", "scenarios")).model_dump(mode="json", exclude_unset=True)
        d["env"].setdefault("pad", {}).update({"max_axis_speed_mps": hi, "speed_mps": [lo, hi]})
        return with_controller(parse_profile(d), "crazyflie-pid")
    return with_controller(load_profile(resolve_profile(name, "scenarios")), "crazyflie-pid")


def like(cls, b: Agent, guidance=None):
    """``cls`` (an Agent subclass) with ``b``'s network and contract, and ``guidance`` if given."""
    return cls(b.actor, b.source, b.action_scale_m, b.policy_hz, b.observation, b.observation_layout,
               b.action_mode, guidance or b.guidance)


def table(label, width, names, variants, make, eps, seed, mean=True):
    """Print success and mean offset per scenario for the agent ``make(variant)`` of each variant."""
    profiles = [scenario(s) for s in names]
    print(label.ljust(width), " ".join(f"{s:>15s}" for s in names) + ("    mean" if mean else ""), flush=True)
    for v in variants:
        ag = make(v)
        cells, success, offset = [], 0.0, 0.0
        for p in profiles:
            s = run_scenario(ag.fit(p), lambda n, dt: ag, eps, seed).summary
            cells.append(f"{100*s['success_rate']:5.1f}% {s['precision_cm']['mean']:4.2f}")
            success += s["success_rate"]; offset += s["precision_cm"]["mean"]
        tail = f" {100*success/len(names):5.1f}% {offset/len(names):4.2f}" if mean else ""
        print(v.ljust(width), " ".join(f"{c:>15s}" for c in cells) + tail, flush=True)
