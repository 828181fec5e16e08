"""``build_report``: run folders in, CSV + markdown tables, PNG figures and ``report.md`` out."""

from __future__ import annotations

from pathlib import Path

from tornadodrone.profiles import load_profile
from tornadodrone.report import figures, paper, tables
from tornadodrone.report.runs import EvalRun, ReportError, TrainRun, load_run

TABLES = [
    ("table1_success", "Table I: landing success rate", tables.success_table),
    ("table2_precision", "Table II: landing precision", tables.precision_table),
    ("table3_precision_wind", "Table III: landing precision with wind disturbance", tables.precision_wind_table),
    ("table4_velocity_correlation", "Table IV: drone vs pad velocity correlation", tables.correlation_table),
    ("table5_wind_recognition", "Wind recognition: Pearson(actual, predicted position)", tables.wind_recognition_table),
]


def build_report(run_dirs: list[Path], out_dir: Path, formats: tuple[str, ...] = ("md", "csv")) -> Path:
    """Write every table and figure for ``run_dirs`` into ``out_dir``; return the path of report.md."""
    bad = set(formats) - {"md", "csv"}
    if bad:
        raise ReportError(f"--format: unknown {', '.join(sorted(bad))} (use md, csv)")
    loaded = [load_run(Path(d)) for d in run_dirs]
    evals = [r for r in loaded if isinstance(r, EvalRun)]
    trains = [r for r in loaded if isinstance(r, TrainRun)]
    evals.sort(key=lambda r: r.kind == "baseline")  # agent columns first
    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    md = ["# TornadoDrone report", "", f"Runs: {', '.join(f'`{r.folder}`' for r in loaded)}", "",
          f"Reference columns: {paper.NOTE}.", ""]  # fmt: skip
    if evals:
        for stem, title, make in TABLES:
            df = make(evals)
            if "csv" in formats:
                df.to_csv(out_dir / f"{stem}.csv", index=False)
            text = tables.to_markdown(df)
            if "md" in formats:
                (out_dir / f"{stem}.md").write_text(f"## {title}\n\n{text}")
            md += [f"## {title}", "", text]
            if stem == "table5_wind_recognition":
                md += [paper.WIND_RECOGNITION_TEXT, ""]
    md += ["## Figures", ""]
    for run in evals:
        for name, sc in run.scenarios.items():
            slug = f"{run.folder.name}_{name.lower()}"
            for kind, make in (("trajectory", figures.trajectory_figure), ("velocity", figures.velocity_figure)):
                p = make(sc, fig_dir / f"{kind}_{slug}.png")
                md.append(f"![{name} {kind} ({run.label})](figures/{p.name})")
        p = figures.wind_recognition_figure(run, fig_dir / f"wind_recognition_{run.folder.name}.png")
        md.append(f"![wind recognition ({run.label})](figures/{p.name})")
    for run in trains:
        p = figures.training_figure(run, fig_dir / f"training_{run.folder.name}.png")
        md.append(f"![training ({run.folder.name})](figures/{p.name})")
    cfg_source = trains[0].folder if trains else next(iter(evals[0].scenarios.values())).folder if evals else None
    cfg = load_profile(cfg_source / "profile.yaml").env if cfg_source else None
    if cfg is not None:
        p = figures.reward_figure(cfg, fig_dir / "reward.png")
        md.append(f"![reward function](figures/{p.name})")
    report = out_dir / "report.md"
    report.write_text("\n".join(md) + "\n")
    return report
