"""``build_report``: run folders in, markdown tables, a tidy CSV, PNG figures, GIFs and ``report.md`` out.

``results.csv`` (``--format csv``) holds every number of the tables in long format (run,
scenario, metric, value, ci_low, ci_high); the ``table*.md`` files are the wide tables to read.
``comparison.md`` / ``comparison.csv`` set each eval run against each baseline run, per scenario
(present when the report has both kinds).
``animations/<scenario>.gif`` is one short replay per scenario: the same episode seed flown by every
run that has it, side by side. ``figures/offsets.png`` overlays the runs' offset distributions.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from tornadodrone.errors import writing
from tornadodrone.profiles import load_profile
from tornadodrone.report import figures, paper, replay, tables
from tornadodrone.report.runs import EvalRun, ReportError, ScenarioRun, TrainRun, as_text, load_run, unique_names

REPORT_GIF_FRAMES = 12  # per scenario: small and quick (about 0.2 s per frame and panel to draw)
REPORT_GIF_PX = (360, 360)  # per run's panel
REPORT_GIF_FPS = 4.0


class Table(NamedTuple):
    """One table of the report: ``<stem>.md`` and a section of report.md."""

    stem: str
    title: str
    make: Callable[[list[EvalRun]], pd.DataFrame]
    show: Callable[[pd.DataFrame], pd.DataFrame] | None = None  # numbers -> text; set: also writes <stem>.csv
    applies: Callable[[list[EvalRun]], bool] | None = None  # None: always
    note: str = ""  # a paragraph under the table


TABLES = [
    Table("comparison", "Agent vs baseline and the other references: paired difference per scenario",
          tables.comparison_table,
          show=tables.comparison_display, applies=tables.has_comparison, note=tables.COMPARISON_NOTE),
    Table("table1_success", "Table I: landing success rate", tables.success_table),
    Table("table2_precision", "Table II: landing precision", tables.precision_table),
    Table("table3_precision_wind", "Table III: landing precision with wind disturbance", tables.precision_wind_table),
    Table("table4_velocity_correlation", "Table IV: drone vs pad velocity correlation", tables.correlation_table,
          note="A simulated still pad (SPL and its wind variants) does not move, so its runs have no row."),
    Table("table5_wind_recognition", "Wind recognition: Pearson(actual, predicted position)",
          tables.wind_recognition_table, note=paper.WIND_RECOGNITION_TEXT),
]  # fmt: skip


def output_entries() -> list[str]:
    """The names a report (or a sweep's report) writes directly into its folder."""
    tables = [f"{t.stem}.md" for t in TABLES] + [f"{t.stem}.csv" for t in TABLES if t.show]
    return ["report.md", "figures", "animations", "results.csv", "trials.md", "seeds.md", *tables]


def _per_scenario(value: object) -> str:
    """A run.json field that is one value or ``{scenario: value}``, as text (``8``; ``SPL 8, LMPL 4``)."""
    if isinstance(value, dict):
        if value and len({str(v) for v in value.values()}) == 1:
            return str(next(iter(value.values())))
        return ", ".join(f"{k} {v}" for k, v in value.items()) or "not recorded"
    if isinstance(value, list | tuple):
        return ", ".join(str(v) for v in value) or "not recorded"
    return "not recorded" if value is None else str(value)


def run_line(run: EvalRun) -> str:
    """The header line of one run: name, kind, controller, realism, evaluation seed, episodes per scenario;
    for a run cut short by Ctrl-C or SIGTERM, the scenarios it did not run."""
    line = (f"- `{run.name}`: {run.kind}, controller {run.flown}, realism {run.realism or 'not recorded'}, "
            f"evaluation seed {_per_scenario(run.meta.get('seed'))}, "
            f"episodes per scenario {_per_scenario(run.meta.get('episodes'))}")  # fmt: skip
    cut = run.meta.get("interrupted")
    if isinstance(cut, dict):
        line += f"; interrupted, not run: {_per_scenario(cut.get('scenarios_not_run'))}"
    return line


def _slug(name: str) -> str:
    """A run name as a file-name part (``a/agent`` -> ``a-agent``)."""
    return name.replace("/", "-")


def _same_episode(sc: ScenarioRun, seed: int) -> int | None:
    """The index of the episode flown with episode seed ``seed`` in ``sc``, if it has one."""
    hits = np.flatnonzero(sc.episodes["seed"].to_numpy().astype(str) == str(seed))
    return int(hits[0]) if len(hits) else None


def _animations(evals: list[EvalRun], out_dir: Path, step: Callable[[str], None]) -> list[str]:
    """One short GIF per scenario: the episode the trajectory figure shows, flown by every run that has it.

    The first run with the scenario picks the episode; the others fly the same episode seed, side
    by side (agent and baseline on the same pad, wind and start).
    """
    md, done = ["## Episodes", ""], set()
    for run in evals:
        for name, sc in run.scenarios.items():
            if name in done:
                continue
            done.add(name)
            episode = figures.representative_episode(sc)
            seed = sc.episodes["seed"].iloc[episode]
            panels = [(run.label, sc, episode)]
            for other in evals:
                twin = other.scenarios.get(name) if other is not run else None
                k = None if twin is None else _same_episode(twin, seed)
                if k is not None:
                    panels.append((other.label, twin, k))
            path = out_dir / "animations" / f"{name.lower()}.gif"
            drawn = replay.replay_side_by_side(panels, path, max_frames=REPORT_GIF_FRAMES, play_fps=REPORT_GIF_FPS,
                                               size_px=REPORT_GIF_PX)  # fmt: skip
            if drawn:
                md.append(f"![{name} episode seed {seed} ({', '.join(drawn)})](animations/{path.name})")
            else:  # a flight that ended before the agent flew (no Crazyflie, a lost link): nothing to draw
                md.append(f"{name}: no animation, its episode has no traced steps")
            step(f"animation {name}")
    return [*md, ""]


def build_report(run_dirs: list[Path], out_dir: Path, formats: tuple[str, ...] = ("md", "csv"),
                 prepare: Callable[[], object] | None = None,
                 on_progress: Callable[[int, int, str], None] | None = None) -> Path:  # fmt: skip
    """Write every table and figure for ``run_dirs`` into ``out_dir``; return the path of report.md.

    ``prepare`` (the CLI's output-folder check) runs once every run folder has been read and
    validated, so a bad run is refused before anything is created or cleared. ``on_progress``
    is called with ``(done, total, what)`` after each table, animation and figure.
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
    # the reward figure's profile too (a training run's own, else the first scenario's)
    cfg_source = trains[0].folder if trains else next(iter(evals[0].scenarios.values())).folder if evals else None
    cfg = load_profile(cfg_source / "profile.yaml").env if cfg_source else None
    if prepare is not None:
        prepare()
    scenarios = {name for r in evals for name in r.scenarios}
    total = (len(TABLES) + len(scenarios) + 1 + sum(2 * len(r.scenarios) + 1 for r in evals) + len(trains) + 1
             if evals else len(trains) + 1)  # fmt: skip
    done = [0]

    def step(what: str) -> None:
        done[0] += 1
        if on_progress is not None:
            on_progress(min(done[0], total), total, what)

    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    md = ["# TornadoDrone report", "", f"Runs: {', '.join(f'`{as_text(str(r.folder))}`' for r in loaded)}", ""]
    md += [run_line(r) for r in evals]
    md += [f"- `{train_names[id(r)]}`: training run" for r in trains]
    md += ["", f"Reference columns: {paper.NOTE}.", ""]
    for table in TABLES if evals else []:
        step(f"table {table.stem}")
        if table.applies is not None and not table.applies(evals):
            continue
        df = table.make(evals)
        text = tables.to_markdown(table.show(df) if table.show else df)
        if "md" in formats:
            with writing(out_dir / f"{table.stem}.md"):
                (out_dir / f"{table.stem}.md").write_text(f"## {table.title}\n\n{text}")
        if table.show and "csv" in formats:
            with writing(out_dir / f"{table.stem}.csv"):
                df.to_csv(out_dir / f"{table.stem}.csv", index=False)
        md += [f"## {table.title}", "", text]
        if table.note:
            md += [table.note, ""]
    if evals and "csv" in formats:
        with writing(out_dir / "results.csv"):
            tables.tidy_results(evals).to_csv(out_dir / "results.csv", index=False)
        md += ["All numbers in long format (run, scenario, metric, value, ci_low, ci_high): `results.csv`.", ""]
    if evals:
        md += _animations(evals, out_dir, step)
    md += ["## Figures", ""]
    if evals:
        p = figures.offsets_figure(evals, fig_dir / "offsets.png")
        md.append(f"![touchdown offsets of every run](figures/{p.name})")
        step("offsets figure")
    for run in evals:
        for name, sc in run.scenarios.items():
            slug = f"{_slug(run.name)}_{name.lower()}"
            for kind, make in (("trajectory", figures.trajectory_figure), ("velocity", figures.velocity_figure)):
                p = make(sc, fig_dir / f"{kind}_{slug}.png", run.label)
                md.append(f"![{name} {kind} ({run.label})](figures/{p.name})")
                step(f"{kind} figure {run.name} {name}")
        p = figures.wind_recognition_figure(run, fig_dir / f"wind_recognition_{_slug(run.name)}.png")
        md.append(f"![wind recognition ({run.label})](figures/{p.name})")
        step(f"wind figure {run.name}")
    for run in trains:
        p = figures.training_figure(run, fig_dir / f"training_{_slug(train_names[id(run)])}.png",
                                    train_names[id(run)])  # fmt: skip
        md.append(f"![training ({train_names[id(run)]})](figures/{p.name})")
        step(f"training figure {train_names[id(run)]}")
    if cfg is not None:
        p = figures.reward_figure(cfg, fig_dir / "reward.png")
        md.append(f"![reward function](figures/{p.name})")
    step("reward figure")
    report = out_dir / "report.md"
    with writing(report):
        report.write_text("\n".join(md) + "\n")
    return report
