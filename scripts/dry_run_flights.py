"""N dry-run flights of an agent: `python scripts/dry_run_flights.py [--flights 10] [--policy F] [--scenario lmpl]`.

Each flight is `tornado fly` with ``profiles/flight/dry-run.yaml``: unmodified cflib over its
UDP link to our emulator, which flies the scenario's world (emulator seed ``k`` for flight
``k``, 1..N). Prints one line per flight (exit code, outcome, touchdown offset [cm]) and the
count within ``--within-cm`` of the pad centre. Flight folders go under ``--out``.
Bad input: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

from tornadodrone.policy import BUNDLED_POLICY
from tornadodrone.profiles import resolve_profile

ROOT = Path(__file__).resolve().parents[1]


def fly(profile: dict, policy: Path, out: Path) -> tuple[int, str, float]:
    """One dry run; (exit code, outcome, touchdown offset cm or NaN)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "flight.yaml"
    path.write_text(yaml.safe_dump(profile, sort_keys=False))
    cmd = [sys.executable, "-m", "tornadodrone.cli", "fly", "--profile", str(path), "--policy", str(policy),
           "--out", str(out / "run")]  # fmt: skip
    rc = subprocess.run(cmd, capture_output=True, text=True).returncode
    summary = out / "run" / "flight" / "summary.json"
    if not summary.is_file():
        return rc, "no flight log", float("nan")
    data = json.loads(summary.read_text())
    offset = data["precision_cm"]["mean"]
    return rc, "landed" if data["success_rate"] == 1.0 else data.get("reason", "not landed"), offset


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=10)
    ap.add_argument("--policy", type=Path, default=BUNDLED_POLICY)
    ap.add_argument("--scenario", default="lmpl", help="the emulator's world (a scenario id)")
    ap.add_argument("--within-cm", type=float, default=5.0)
    ap.add_argument("--out", type=Path, default=None, help="flight folders (default: a temporary folder)")
    args = ap.parse_args(argv)
    if not 1 <= args.flights <= 1000:
        print(f"--flights: {args.flights} is outside 1-1000", file=sys.stderr)
        return 2
    if not args.policy.is_file():
        print(f"--policy {args.policy}: no such file", file=sys.stderr)
        return 2
    base = yaml.safe_load(resolve_profile("dry-run", "flight").read_text())
    out = args.out or Path(tempfile.mkdtemp(prefix="dry-runs-"))
    within = 0
    for k in range(1, args.flights + 1):
        prof = json.loads(json.dumps(base))
        prof["flight"]["emulator"].update({"scenario": args.scenario, "seed": k})
        rc, outcome, offset = fly(prof, args.policy.resolve(), out / f"flight-{k:02d}")
        ok = rc == 0 and offset == offset and offset <= args.within_cm
        within += ok
        print(f"flight {k:2d}: exit {rc}, {outcome}, touchdown offset {offset:.1f} cm", flush=True)
    print(f"{within}/{args.flights} flights landed within {args.within_cm:g} cm of the pad centre ({out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
