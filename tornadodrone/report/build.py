"""``build_report``: run folders in, markdown tables, a tidy CSV, PNG figures, GIFs and ``report.md`` out.

``results.csv`` (``--format csv``) holds every number of the tables in long format (run,
scenario, metric, value, ci_low, ci_high); the ``table*.md`` files are the wide tables to read.
``animations/<scenario>.gif`` is one short replay per scenario (the first run that has it).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from tornadodrone.profiles import load_profile
from tornadodrone.report import figures, paper, replay, tables
from tornadodrone.report.runs import EvalRun, ReportError, TrainRun, load_run, unique_names

REPORT_GIF_FRAMES = 12  # per scenario: small and quick (about 0.2 s per frame to draw)
REPORT_GIF_PX = (288, 288)
REPORT_GIF_FPS = 4.0

TABLES = [
    ("table1_success", "Table I: landing success rate", tables.success_table),
    ("table2_precision", "Table II: landing precision", tables.precision_table),
    ("table3_precision_wind", "Table III: landing precision with wind disturbance", tables.precision_wind_table),
    ("table4_velocity_correlation", "Table IV: drone vs pad velocity correlation", tables.correlation_table),
    ("table5_wind_recognition", "Wind recognition: Pearson(actual, predicted position)", tables.wind_recognition_table),
]


def _slug(name: str) -> str:
    """A run name as a file-name part (``a/agent`` -> ``a-agent``)."""
    return name.replace("/", "-")


def _animations(evals: list[EvalRun], out_dir: Path) -> list[str]:
    """One short GIF per scenario, of the episode the trajectory figure shows, from the first run that has it."""
    md, done = ["## Episodes", ""], set()
    for run in evals:
        for name, sc in run.scenarios.items():
            if name in done:
                continue
            done.add(name)
            episode = figures.representative_episode(sc)
            path = replay.replay_scenario(sc, episode, out_dir / "animations" / f"{name.lower()}.gif",
                                          max_frames=REPORT_GIF_FRAMES, play_fps=REPORT_GIF_FPS,
                                          size_px=REPORT_GIF_PX)  # fmt: skip
            md.append(f"![{name} episode {episode} ({run.label})](animations/{path.name})")
    return [*md, ""]


def build_report(run_dirs: list[Path], out_dir: Path, formats: tuple[str, ...] = ("md", "csv"),
                 prepare: Callable[[], object] | None = None) -> Path:  # fmt: skip
    """Write every table and figure for ``run_dirs`` into ``out_dir``; return the path of report.md.

    ``prepare`` (the CLI's output-folder check) runs once every run folder has been read and
    validated, so a bad run is refused before anything is created or cleared.
    """
    bad = set(formats) - {"md", "csv"}
    if bad or not formats:
        raise ReportError(f"--format: unknown {', '.join(sorted(bad)) or '(empty)'} (use md, csv)")
    resolved = [Path(d).resolve() for d in run_dirs]
    twice = sorted({str(d) for d in resolved if resolved.count(d) > 1})
    if twice:
        raise ReportError(f"{twice[0]}: given twice; each run folder is reported once")
    loaded = [load_run(Path(d)) for d in run_dirs]
    names = unique_names([Path(d) for d in run_dirs])
    train_names = {id(run): name for run, name in zip(loaded, names, strict=True)}
    for run, name in zip(loaded, names, strict=True):
        if isinstance(run, EvalRun):
            run.name = name
    evals = [r for r in loaded if isinstance(r, EvalRun)]
    trains = [r for r in loaded if isinstance(r, TrainRun)]
    evals.sort(key=lambda r: r.kind == "baseline")  # agent columns first
    for run in evals:  # the figures read each profile and traces: a bad one is refused before --out is touched
        for sc in run.scenarios.values():
            load_profile(sc.folder / "profile.yaml")
            sc.traces()
    if prepare is not None:
        prepare()
    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    md = ["# TornadoDrone report", "", f"Runs: {', '.join(f'`{r.folder}`' for r in loaded)}", ""]
    for r in evals:
        md.append(f"- `{r.name}`: {r.kind}, controller {r.controller}, realism {r.realism or 'not recorded'}")
    md += ["", f"Reference columns: {paper.NOTE}.", ""]
    if evals:
        for stem, title, make in TABLES:
            df = make(evals)
            text = tables.to_markdown(df)
            if "md" in formats:
                (out_dir / f"{stem}.md").write_text(f"## {title}\n\n{text}")
            md += [f"## {title}", "", text]
            if stem == "table4_velocity_correlation":
                md += ["A simulated still pad (SPL and its wind variants) does not move, so its runs have no row.", ""]
            if stem == "table5_wind_recognition":
                md += [paper.WIND_RECOGNITION_TEXT, ""]
    if evals and "csv" in formats:
        tables.tidy_results(evals).to_csv(out_dir / "results.csv", index=False)
        md += ["All numbers in long format (run, scenario, metric, value, ci_low, ci_high): `results.csv`.", ""]
    if evals:
        md += _animations(evals, out_dir)
    md += ["## Figures", ""]
    for run in evals:
        for name, sc in run.scenarios.items():
            slug = f"{_slug(run.name)}_{name.lower()}"
            for kind, make in (("trajectory", figures.trajectory_figure), ("velocity", figures.velocity_figure)):
                p = make(sc, fig_dir / f"{kind}_{slug}.png")
                md.append(f"![{name} {kind} ({run.label})](figures/{p.name})")
        p = figures.wind_recognition_figure(run, fig_dir / f"wind_recognition_{_slug(run.name)}.png")
        md.append(f"![wind recognition ({run.label})](figures/{p.name})")
    for run in trains:
        p = figures.training_figure(run, fig_dir / f"training_{_slug(train_names[id(run)])}.png")
        md.append(f"![training ({train_names[id(run)]})](figures/{p.name})")
    cfg_source = trains[0].folder if trains else next(iter(evals[0].scenarios.values())).folder if evals else None
    cfg = load_profile(cfg_source / "profile.yaml").env if cfg_source else None
    if cfg is not None:
        p = figures.reward_figure(cfg, fig_dir / "reward.png")
        md.append(f"![reward function](figures/{p.name})")
    report = out_dir / "report.md"
    report.write_text("\n".join(md) + "\n")
    return report
