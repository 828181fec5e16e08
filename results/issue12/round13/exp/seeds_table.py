"""seeds_table.py SEEDS_DIR [ROUND]: round 13's (or ROUND's) three seeds side by side from their cmp.py outputs
(SEEDS_DIR/cmp_seed{1,5,6}_500_seed1.txt), with mean ± std (ddof 1) and the baseline's offset from the same files."""
import re
import statistics
import sys
from pathlib import Path

CELL = re.compile(r"\| (\S+) \| ([\d.]+) % · ([\d.]+) cm \| ([\d.]+) % · ([\d.]+) cm \|")
folder, seeds = Path(sys.argv[1]), (1, 5, 6)
rnd = sys.argv[2] if len(sys.argv) > 2 else "13"
rows = {s: {m[1]: m.groups()[1:] for m in CELL.finditer((folder / f"cmp_seed{s}_500_seed1.txt").read_text())}
        for s in seeds}
print(f"Round {rnd}'s recipe (tornado.yaml, then scripts/tune_guidance.py with round {rnd}'s default grid on the selection "
      "seed), 500 episodes per scenario, seed 1, crazyflie-pid; success · mean touchdown offset [cm]. Seed 1: the "
      "bundle's network from its training law; seeds 5 and 6: round 8's trainings.\n")
print("| scenario | " + " | ".join(f"seed {s}" for s in seeds) + " | success, mean ± std | offset [cm], mean ± std |"
      " baseline [cm] |")
print("|---" * (len(seeds) + 4) + "|")
for name in rows[seeds[0]]:
    succ = [float(rows[s][name][0]) for s in seeds]
    off = [float(rows[s][name][1]) for s in seeds]
    cells = " | ".join(f"{a:.1f} % · {b:.2f}" for a, b in zip(succ, off))
    print(f"| {name} | {cells} | {statistics.mean(succ):.1f} ± {statistics.stdev(succ):.1f} % | "
          f"{statistics.mean(off):.2f} ± {statistics.stdev(off):.2f} | {rows[seeds[0]][name][3]} |")
