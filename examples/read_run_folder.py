"""Read a run folder written by `tornado eval`, `baseline` or `fly`: `python examples/read_run_folder.py RUN`.

A run folder is plain files: ``run.json`` (what ran), and per scenario ``summary.json``,
``episodes.csv`` (one row per episode) and ``traces.npz`` (the flown trajectories, no pickle).
This prints each scenario's success and offset from the summaries, recomputes the success
from the episodes, and reads the first episode's trajectory.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

if __name__ == "__main__":
    run = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/demo/agent")
    meta = json.loads((run / "run.json").read_text())
    print(f"{run}: {meta['kind']} of {meta['controller']}, realism {meta.get('realism')}, seed {meta['seed']}")
    for folder in sorted(p for p in run.iterdir() if (p / "summary.json").is_file()):
        summary = json.loads((folder / "summary.json").read_text())
        episodes = pd.read_csv(folder / "episodes.csv")
        landed = episodes[episodes["outcome"] == "success"]
        assert abs(len(landed) / len(episodes) - summary["success_rate"]) < 1e-9
        with np.load(folder / "traces.npz", allow_pickle=False) as traces:
            first = {name: traces[name].shape for name in traces.files[:3]}
        print(f"  {summary['scenario']:<14} success {100 * summary['success_rate']:5.1f} %  "
              f"offset {landed['touchdown_offset_cm'].mean():.2f} cm over {len(landed)} landings  traces {first}")
