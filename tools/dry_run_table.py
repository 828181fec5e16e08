"""The dry-run table of docs/flight.md: each dry run's touchdown against the simulator's p90 offset.

Usage: python tools/dry_run_table.py SIM_RUN FLIGHT_RUN...

SIM_RUN is a `tornado eval` run folder of the flights' scenario (`make dry-runs` writes one with
500 episodes); each FLIGHT_RUN a `tornado fly` run folder. Prints a markdown table and how many
flights landed within the simulator's 90th-percentile touchdown offset.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from tornadodrone.runfolder import read_run


def main(sim: Path, flights: list[Path]) -> None:
    sim_run = read_run(sim)
    (scenario,) = sim_run.scenarios.values()
    landed = scenario.episodes[scenario.episodes["outcome"] == "success"]
    p90 = float(np.percentile(landed["touchdown_offset_cm"], 90))
    print(f"simulator, {scenario.name}, {len(scenario.episodes)} episodes: success "
          f"{len(landed) / len(scenario.episodes):.1%}, offset p90 {p90:.2f} cm\n")
    print("| flight | seed | outcome | touchdown offset (cm) | within p90 |\n|---|---|---|---|---|")
    within = 0
    for folder in sorted(flights, key=lambda f: (len(f.name), f.name)):  # seed-2 before seed-10
        run = read_run(folder)
        (flight,) = run.scenarios.values()
        row = flight.episodes.iloc[0]
        seed = run.meta.get("seed")
        ok = row["outcome"] == "success" and row["touchdown_offset_cm"] <= p90
        within += ok
        offset = row["touchdown_offset_cm"]
        print(f"| {folder.name} | {seed} | {row['outcome']} | {offset:.2f} | {'yes' if ok else 'no'} |")
    print(f"\n{within} of {len(flights)} dry runs landed within the simulator's p90 offset ({p90:.2f} cm)")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__.strip().splitlines()[2])
    main(Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]])
