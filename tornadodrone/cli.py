"""The ``tornado`` command line: thin wrappers that parse, call the library, print.

Exit codes: 0 success; 2 bad input (a profile with a wrong field, an unreadable file, a
missing or corrupt policy file, an unknown scenario, an option out of range, an output path
that cannot be written, an existing run folder without ``--force``/``--resume``). Every
:class:`~tornadodrone.errors.TornadoError` and every ``OSError`` a command lets through is
caught once, in :class:`_Commands`, and printed as one line.
"""

from __future__ import annotations

import errno
import inspect
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, get_args

import typer
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup

import tornadodrone
from tornadodrone.errors import (
    FULL_DISK_ERRNOS,
    INTERRUPT_SIGNALS,
    BadInputError,
    ExitCode,
    TornadoError,
    raise_interrupt,
)
from tornadodrone.outdir import prepare_output_folder, refuse_output_over_inputs, release_folders, run_entries
from tornadodrone.profiles import (
    DRY_RUN_MOCAP,
    MAX_EPISODES,
    MAX_TRAIN_STEPS,
    SEED_MAX,
    EmulateConfig,
    MocapType,
    Profile,
    ProfileError,
    dump_profile,
    load_profile,
    parse_profile,
    read_yaml_file,
    resolve_one_scenario,
    resolve_profile,
    resolve_scenarios,
    with_controller,
    with_law_changes,
)
from tornadodrone.progress import make_progress

if TYPE_CHECKING:  # the policy package pulls torch: imported where a command needs it
    from tornadodrone.policy import Agent

try:  # recent typers vendor click as typer._click and raise its UsageError; older ones raise click's
    from typer._click.exceptions import UsageError as _UsageError
except ImportError:  # pragma: no cover - depends on the installed typer
    from click import UsageError as _UsageError


def _printable(text: str) -> str:
    """``text`` on one line: control characters (a newline, an ANSI escape in a path) shown escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


# A write that failed for want of room or a working device: output failed, the input was fine.
_OUTPUT_ERRNOS = {*FULL_DISK_ERRNOS, errno.EIO, errno.EPIPE}


def _stdout_failed() -> bool:
    """Whether stdout cannot take output (a full disk, ``> /dev/full``); then it is replaced by /dev/null.

    The replacement keeps the interpreter's own flush at exit from failing a second time.
    """
    if sys.stdout is None:  # started with stdout closed (`>&-`)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the process
        return True
    try:
        sys.stdout.write("\n")  # a failed write may have dropped its buffer: probe with one more
        sys.stdout.flush()
        return False
    except (OSError, ValueError):
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the process
        return True


def _error(message: str) -> None:
    typer.echo(f"error: {_printable(message)}", err=True)


class _Commands(TyperGroup):
    """The command group: a TornadoError, an OSError or a bad option value becomes one line and its exit code."""

    def parse_args(self, ctx, args):  # noqa: ANN001, ANN201 - click's signature
        """Refuse an empty argument (``--out ''``, ``--out=``): an unset shell variable, not a path."""
        for i, arg in enumerate(args):
            if arg == "" or (arg.startswith("--") and arg.endswith("=")):
                option = arg[:-1] if arg else (args[i - 1] if i and args[i - 1].startswith("-") else "an argument")
                typer.echo(f"error: {option}: empty value (an unset shell variable?); give one", err=True)
                raise typer.Exit(ExitCode.BAD_INPUT)
        return super().parse_args(ctx, args)

    def invoke(self, ctx):  # noqa: ANN001, ANN201 - click's signature
        _tolerant_output()
        previous = _sigterm_as_ctrl_c()
        try:
            return self._invoke(ctx)
        finally:
            release_folders()  # the command's output folders, for the next command in this process
            for sig, handler in previous.items():  # not after a signal ended the command: a second one stays
                if signal.getsignal(sig) is raise_interrupt:  # ignored until the process exits, soon
                    signal.signal(sig, handler)

    def _invoke(self, ctx):  # noqa: ANN001, ANN202
        try:
            return super().invoke(ctx)
        except TornadoError as exc:
            _error(str(exc))
            raise typer.Exit(exc.exit_code) from None
        except _UsageError as exc:  # a bad option value: one line too, not click's usage box
            where = f"tornado {exc.ctx.info_name}: " if exc.ctx is not None else ""
            _error(f"{where}{' '.join(exc.format_message().split())} (see --help)")
            raise typer.Exit(ExitCode.BAD_INPUT) from None
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM (_sigterm_as_ctrl_c): one line; `finally` blocks ran
            _error(f"tornado {ctx.invoked_subcommand or ''}: interrupted")
            raise typer.Exit(ExitCode.INTERRUPTED) from None
        except BrokenPipeError:  # the reader of stdout went away (`tornado ... | head -1`)
            _stdout_failed()
            _error("stdout: the reader closed the pipe (Broken pipe)")
            raise typer.Exit(ExitCode.OUTPUT) from None
        except RuntimeError as exc:  # Python 3.11's Path.resolve() on a loop of symbolic links; anything else is a bug
            message = str(exc)
            if not message.startswith("Symlink loop from "):
                raise
            loop = message.removeprefix("Symlink loop from ").strip("'")
            _error(f"{loop}: a loop of symbolic links")
            raise typer.Exit(ExitCode.BAD_INPUT) from None
        except MemoryError:  # one line, not a traceback; nothing was half-written before the allocation failed
            _error(f"tornado {ctx.invoked_subcommand or ''}: not enough memory for what was asked; use fewer "
                   "episodes or envs, or a smaller network")  # fmt: skip
            raise typer.Exit(ExitCode.BAD_INPUT) from None
        except OSError as exc:
            stdout = not exc.filename and _stdout_failed()
            where = f"{exc.filename}: " if exc.filename else "stdout: " if stdout else ""
            why = exc.strerror or str(exc)
            blocker = _file_in_the_way(exc)
            if blocker is not None:  # mkdir's "File exists" / "Not a directory" do not say which path is the file
                where, why = f"{blocker}: ", "a file where a folder is needed"
            _error(f"{where}{why}")
            output = stdout or exc.errno in _OUTPUT_ERRNOS
            raise typer.Exit(ExitCode.OUTPUT if output else ExitCode.BAD_INPUT) from None


def _file_in_the_way(exc: OSError) -> str | None:
    """For a failed mkdir (EEXIST or ENOTDIR), the path that is a file where a folder was needed; else None."""
    if exc.errno not in (errno.EEXIST, errno.ENOTDIR) or not isinstance(exc.filename, str):
        return None
    for path in (exc.filename, *(str(p) for p in Path(exc.filename).parents)):
        if os.path.lexists(path):
            return path if os.path.isfile(path) else None
    return None


def _tolerant_output() -> None:
    """A path whose bytes are not UTF-8 (surrogates, in Python) prints as those bytes, or replaced where the
    stream is not UTF-8, rather than failing the command at its last line (a strict stdout, as under many
    desktop locales)."""
    for stream in (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) != "strict" or not hasattr(stream, "reconfigure"):
            continue
        utf8 = (getattr(stream, "encoding", None) or "").lower().replace("-", "") == "utf8"
        try:
            stream.reconfigure(errors="surrogateescape" if utf8 else "replace")
        except (ValueError, OSError):  # a stream that cannot change now keeps its rule
            pass


def _sigterm_as_ctrl_c() -> dict:
    """SIGTERM and SIGHUP end a command as Ctrl-C does: its ``finally`` blocks flush and release what it
    holds, one line, exit 130 (a flight lands; the emulator stops, exit 0: each installs its own); after the
    first, every such signal is ignored (:func:`raise_interrupt`). Returns ``{signal: handler it replaced}``,
    empty where it left the signals alone (not the main thread, or handlers of someone else's already set:
    under ``nohup`` SIGHUP stays ignored)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    # each at its default: Python's Ctrl-C handler, or SIG_DFL (SIGTERM and SIGHUP, the terminal or ssh session
    # gone, kill the process there and lose run.json)
    defaults = {sig: signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL
                for sig in INTERRUPT_SIGNALS}  # fmt: skip
    return {sig: signal.signal(sig, raise_interrupt) for sig, default in defaults.items()
            if signal.getsignal(sig) == default}  # fmt: skip


app = typer.Typer(
    cls=_Commands,
    help="TornadoDrone: land a Crazyflie on a moving, windy platform.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
class _Console(Console):
    """rich's console, except that a closed stdout is our one-line error (exit 74), not rich's silent exit 1 (a
    pipe whose reader left) or silence (a stdout closed from the start)."""

    def print(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003 - rich's signature
        if self._file is None and sys.stdout is None:  # started with stdout closed (`>&-`): rich would drop it
            raise OSError(errno.EBADF, "closed, so what the command prints reaches no one")
        super().print(*args, **kwargs)

    def on_broken_pipe(self) -> None:
        self.quiet = True
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's last flush goes nowhere, quietly
        raise BrokenPipeError(32, "Broken pipe")


console = _Console(soft_wrap=True)  # a message is one line however long (a path scripts read); tables fit the width
EXIT_BAD_INPUT = 2
_QUIET = {"on": False}  # set by --quiet: no progress bars or spinners


class _StderrHandler(logging.StreamHandler):
    """Writes to the current ``sys.stderr`` (test runners swap it between commands)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def setup_logging(verbose: bool = False, quiet: bool = False) -> None:
    """Log records to stderr: warnings by default, ``--verbose`` adds info and debug, ``--quiet`` errors only."""
    root = logging.getLogger()
    for h in [h for h in root.handlers if isinstance(h, _StderrHandler)]:
        root.removeHandler(h)
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    root.addHandler(handler)
    root.setLevel(logging.ERROR if quiet else logging.INFO if verbose else logging.WARNING)
    logging.getLogger("tornadodrone").setLevel(logging.DEBUG if verbose else logging.NOTSET)
    _QUIET["on"] = quiet


def _version(value: bool) -> None:
    if value:
        typer.echo(f"tornado {tornadodrone.__version__}")
        raise typer.Exit()


@app.callback()
def main(
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log progress details (info, debug).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Errors only; no progress bars.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """TornadoDrone: land a Crazyflie on a moving, windy platform."""
    setup_logging(verbose, quiet)
    _check_environment()


def _check_environment() -> None:
    """Refuse, in one line, an environment setting the compiled world cannot start with."""
    raw = os.environ.get("NUMBA_NUM_THREADS")
    if raw is not None:
        n = int(raw) if raw.strip().isdigit() else 0
        if n < 1:
            _fail(f"NUMBA_NUM_THREADS={raw!r}: give a whole number of threads, at least 1 (or unset it)")


@contextmanager
def _counted(name: str, unit: str, first: str = ""):
    """A transient bar ``NAME done/total UNIT what`` (plain lines off a terminal; nothing with --quiet).

    Yields ``update(done, total, what="")``, the callback a long step reports through.
    """
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn

    count = TextColumn(f"{{task.completed}}/{{task.total}} {unit} {{task.fields[info]}}")
    with make_progress(console, TextColumn(name), BarColumn(), count, TimeElapsedColumn(), quiet=_QUIET["on"],
                       transient=True) as bar:  # fmt: skip
        task = bar.add_task(name, total=None, info=first, unit=unit)
        yield lambda done, total, what="": bar.update(task, total=total, completed=done, info=what)


def _status(message: str):
    return nullcontext() if _QUIET["on"] or not console.is_terminal else console.status(message)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    _error(message)  # plain echo: one line, never re-wrapped
    raise typer.Exit(code)


def _check_range(option: str, value: int | None, lo: int, hi: int) -> None:
    """An option left out (None) means the profile's value; one given must lie in [lo, hi]."""
    if value is not None and not lo <= value <= hi:
        _fail(f"{option} must be in [{lo}, {hi}], got {value}")


@app.command()
def check(
    profile: Annotated[
        str, typer.Argument(help="YAML file, or a shipped profile: default, scenarios/lmpl, train/tornado, ...")
    ],
    resolved: Annotated[Path | None, typer.Option(help="Also write the profile with every default filled in.")] = None,
) -> None:
    """Validate a profile (a sweep profile too); print its name and task, or one line naming the bad field (exit 2)."""
    try:
        profile = resolve_profile(profile)
        if resolved is not None and _same_file(Path(str(profile)), Path(resolved)):
            _fail(f"--resolved {resolved}: is the profile being checked; write the resolved form elsewhere")
        data = read_yaml_file(profile)
        if isinstance(data, dict) and "base" in data:  # a sweep profile: its own fields, then its base's
            _check_sweep(data, Path(str(profile)), resolved)
            return
        prof = parse_profile(data, str(profile))
    except BadInputError as exc:
        _fail(str(exc))
    if prof.flight is not None:  # what `tornado fly` checks before it starts, so that ok means it would
        _check_flight(prof)
    if resolved is not None:  # first: "ok" is said only when all that was asked is done
        dump_profile(prof, resolved)
    if prof.flight is not None:
        f = prof.flight
        flown = f"a dry run of {f.emulator.scenario}" if f.emulator is not None else "a real Crazyflie"
        console.print(f"{profile}: ok — '{prof.name}', flight over {f.uri}, mocap {f.mocap.type}, {flown}")
        return
    env = prof.env
    console.print(
        f"{profile}: ok — '{prof.name}', pad {'/'.join(env.pad.motions)}, "
        f"impeller {env.wind.impeller.rpm:.0f} rpm, training wind {'on' if env.wind.training else 'off'}, "
        f"{env.policy_hz} Hz policy over {env.physics_hz} Hz physics"
    )


def _training_profile(name: str) -> Profile:
    """The training profile ``name``; a flight profile (a ``flight`` section and no ``train`` one) is refused, for
    it would train on every default and ignore its flight."""
    path = resolve_profile(name, "train")
    data = read_yaml_file(path)
    if isinstance(data, dict) and "flight" in data and "train" not in data:
        _fail(f"{path}: a flight profile (a flight section, no train section); train takes a training profile, "
              "e.g. profiles/train/tornado.yaml")  # fmt: skip
    return parse_profile(data, str(path))


def _check_flight(prof: Profile) -> None:
    """A flight section's link URI, dry-run scenario and policy file, as ``tornado fly`` checks them (exit 2 if
    bad; the policy as ``fly`` reads it, relative to the working folder)."""
    from tornadodrone.link.crazyflie_link import check_uri
    from tornadodrone.policy import Agent

    try:
        check_uri(prof.flight.uri, resolve=False)
        if prof.flight.emulator is not None:
            resolve_one_scenario(prof.flight.emulator.scenario, "flight.emulator.scenario")
    except BadInputError as exc:
        _fail(str(exc))
    if prof.flight.policy is not None:
        try:
            Agent.load(Path(prof.flight.policy))
        except BadInputError as exc:  # PolicyError: one line naming the file
            _fail(f"flight.policy: {exc}")


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file: one path, a symbolic or a hard link."""
    try:
        return a.samefile(b)
    except OSError:  # either missing: not the same file
        return False


def _check_sweep(data: dict, path: Path, resolved: Path | None) -> None:
    from tornadodrone.sweep.config import parse_sweep_profile

    if resolved is not None:
        raise BadInputError(f"--resolved: {path} is a sweep profile; `tornado check` its base for the resolved form")
    sweep, base = parse_sweep_profile(data, path)
    space = f"{len(sweep.search.space)} parameter(s) x {len(sweep.seeds)} seed(s)"
    console.print(f"{path}: ok — sweep '{sweep.name}', {sweep.search.method} over {space}, base '{base.name}'")


@app.command()
def bench(quick: Annotated[bool, typer.Option(help="Fewer repeats, for a smoke run.")] = False) -> None:
    """Measure world throughput (drone-physics-steps/s, PID in the loop) and VecEnv env-steps/s."""
    from tornadodrone.bench import run_all

    with _counted("bench", "figures", "numba compiles on first use") as update:
        results = run_all(quick=quick, on_progress=update)
    table = Table(title="TornadoDrone throughput (medians)")
    for col in ("what", "N", "rate", "unit"):
        table.add_column(col, justify="right" if col in ("N", "rate") else "left")
    for r in results:
        table.add_row(r.name, str(r.n), f"{r.rate:.2f}" if r.unit.startswith("ratio") else f"{r.rate:,.0f}", r.unit)
    console.print(table)


ScenarioOpt = Annotated[
    list[str] | None,
    typer.Option(help="Scenario id (spl, lmpl, cmpl, ctl, spl-wd-4500, ..., chase), 'all' (the paper's eight), "
                 "'table' (those and the two chases), 'unseen' (six conditions no training draws), "
                 "or a .yaml path; repeat for several (--scenario spl --scenario chase). Default: all."),
]
EpisodesOpt = Annotated[
    int | None, typer.Option(help=f"Episodes per scenario, 1-{MAX_EPISODES} (default: the profile's).")
]
SeedOpt = Annotated[
    int | None, typer.Option(help=f"Evaluation seed, 0-{SEED_MAX} (default: drawn at random; run.json records it).")
]
OutOpt = Annotated[Path | None, typer.Option(help="Run folder (default: runs/<command>-<time>).")]
EvalSeedsOpt = Annotated[
    int, typer.Option("--seeds", help="Evaluate on this many seeds (--seed and the next ones), --episodes each, "
                      "pooled in one run folder: comparisons rest on more than one seed's draws.")
]
ForceOpt = Annotated[
    bool, typer.Option(help="Write into an existing run folder, first removing what an earlier eval or baseline wrote "
                       "there (its .tornado-output.json lists it); other files stay.")
]


ControllerOpt = Annotated[
    str | None,
    typer.Option(help="Onboard controller: dsl | crazyflie-pid (default: the profile's). Its physics rate and rotor "
                 "lag come with it (dsl 240 Hz, no lag; crazyflie-pid 1000 Hz, 0.13 s) unless the profile pins them."),
]  # fmt: skip


def _load_scenarios(scenarios: list[str] | None, controller: str | None = None,
                    physics: str = "numpy") -> list[Profile]:  # fmt: skip
    """The profiles of every ``--scenario`` (default ``all``), each once, in the order given."""
    try:
        paths = list(dict.fromkeys(p for name in (scenarios or ["all"]) for p in resolve_scenarios(name)))
        profiles = [load_profile(p) for p in paths]
        profiles = [with_controller(p, controller) for p in profiles] if controller is not None else profiles
    except ProfileError as exc:
        _fail(str(exc))
        raise  # unreachable
    from tornadodrone.runfolder import scenario_name_problem

    names: dict[str, str] = {}
    for prof, path in zip(profiles, paths, strict=True):
        problem = scenario_name_problem(prof.name)
        if problem:  # before anything flies: its folder could not be written afterwards
            _fail(f"--scenario {path}: {problem}")
        if prof.name.lower() in names:  # each scenario is a folder of the run, named after it
            _fail(f"--scenario: {path} and {names[prof.name.lower()]} are both named {prof.name!r}")
        names[prof.name.lower()] = str(path)
    for prof in profiles:
        if physics == "pybullet" and prof.env.physics_hz % prof.env.policy_hz:
            _fail(f"--physics pybullet: {prof.name} runs {prof.env.policy_hz} Hz over {prof.env.physics_hz} Hz "
                  "physics; the PyBullet world needs whole physics steps per policy step (try --controller dsl)")
    return profiles


PhysicsOpt = Annotated[str, typer.Option(help="numpy (batched, fast) or pybullet (reference physics, slow).")]
GuiOpt = Annotated[bool, typer.Option(help="With --physics pybullet: open PyBullet's viewer.")]


def _world_factory(physics: str, gui: bool):
    if physics == "numpy":
        if gui:
            _fail("--gui needs --physics pybullet")
        return None
    if physics != "pybullet":
        _fail(f"--physics: unknown {physics!r} (numpy or pybullet)")
    from tornadodrone.env.bullet import BulletWorld

    return lambda cfg, n: BulletWorld(cfg, n=n, gui=gui)


WorkersOpt = Annotated[
    int, typer.Option(help="Shard episodes over this many Ray workers (1: this process; RAY_ADDRESS joins a cluster).")
]


def _check_workers(workers: int, physics: str) -> None:
    if not 1 <= workers <= 1024:
        _fail(f"--workers: must be in [1, 1024], got {workers}")
    if workers > 1 and physics != "numpy":
        _fail("--workers runs the numpy physics only (PyBullet worlds stay in one process)")


def _run_sharded(kind, profiles, controller_for, out, episodes, seed, extra, workers):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from tornadodrone.sweep.cluster import shutdown
    from tornadodrone.sweep.shard import run_suite_sharded

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total} shards"),
                  TimeElapsedColumn(), console=console, transient=True) as bar:  # fmt: skip
        task = bar.add_task(f"{workers} workers", total=None)
        try:
            return run_suite_sharded(profiles, controller_for, kind, out, workers, episodes, seed,
                                     lambda k, n: bar.update(task, completed=k, total=n), extra)  # fmt: skip
        finally:
            shutdown()


def _run_and_print(kind: str, profiles: list[Profile], controller_for, out: Path | None, episodes, seed, extra=None,
                   make_world=None, force: bool = False, workers: int = 1, n_seeds: int = 1):  # fmt: skip
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn

    from tornadodrone.evaluation.suite import run_suite, scenario_dirname

    if seed is None:  # drawn, used and saved in run.json, so the run can be repeated
        import secrets

        seed = secrets.randbits(31)
    if n_seeds > 1:
        if workers > 1:
            _fail(f"--seeds {n_seeds} with --workers {workers}: pooled seeds run in one process (drop --workers)")
        if seed + n_seeds - 1 > SEED_MAX:
            _fail(f"--seed {seed} with --seeds {n_seeds} runs past the largest seed {SEED_MAX}")
        seed = list(range(seed, seed + n_seeds))
    out = out or Path("runs") / f"{kind}-{time.strftime('%Y%m%d-%H%M%S')}"
    prepare_output_folder(out, force, owned=run_entries(scenario_dirname(p.name) for p in profiles))
    if workers > 1:
        results = _run_sharded(kind, profiles, controller_for, out, episodes, seed, extra, workers)
    else:
        columns = (TextColumn("{task.description:14s}"), BarColumn(), TextColumn("{task.completed}/{task.total} steps"),
                   TimeElapsedColumn())  # fmt: skip
        with make_progress(console, *columns, quiet=_QUIET["on"], transient=True) as bar:
            tasks = {p.name: bar.add_task(p.name, total=p.env.max_policy_steps) for p in profiles}
            running: list[str] = []

            def complete(name: str) -> None:  # a scenario whose episodes all ended early still completes
                bar.update(tasks[name], completed=profiles[list(tasks).index(name)].env.max_policy_steps)

            def on_step(name: str, t: int, total: int) -> None:
                if running and running[-1] != name:
                    complete(running[-1])
                if not running or running[-1] != name:
                    running.append(name)
                bar.update(tasks[name], completed=t)

            results = run_suite(profiles, controller_for, kind, out, episodes, seed, on_step, extra, make_world)
            if running:
                complete(running[-1])
    table = Table(title=f"{kind}: {results[0].summary['controller']}  ->  {out}")
    for col in ("scenario", "episodes", "success", "95% CI", "precision cm (mean ± std)", "crashes", "wall s"):
        left = col in ("scenario", "crashes")
        table.add_column(col, justify="left" if left else "right", no_wrap=col == "scenario")
    for r in results:
        s = r.summary
        lo, hi = s["success_ci95"]
        p = s["precision_cm"]
        crashes = ", ".join(f"{k} {v}" for k, v in s["crashes"].items()) or "-"
        rate, ci = f"{100 * s['success_rate']:.1f} %", f"{100 * lo:.0f}-{100 * hi:.0f} %"
        prec = f"{p['mean']:.2f} ± {p['std']:.2f}"
        table.add_row(r.name, str(s["episodes"]), rate, ci, prec, crashes, f"{r.wall_s:.1f}")
    console.print(table)
    seeds = f"seeds {seed[0]}-{seed[-1]}, pooled" if isinstance(seed, list) else f"seed {seed}"
    console.print(f"run folder: {out} ({seeds})")


@app.command()
def baseline(
    scenario: ScenarioOpt = None,
    episodes: EpisodesOpt = None,
    seed: SeedOpt = None,
    out: OutOpt = None,
    physics: PhysicsOpt = "numpy",
    gui: GuiOpt = False,
    force: ForceOpt = False,
    workers: WorkersOpt = 1,
    controller: ControllerOpt = None,
    seeds: EvalSeedsOpt = 1,
    guidance: Annotated[
        list[str] | None,
        typer.Option(help="FIELD=VALUE: fly the baseline with this constant of its law changed, in every scenario "
                     "(e.g. feedback_gain=1; repeat for several; null unsets).")
    ] = None,
) -> None:
    """Run the paper's EKF + PID baseline through scenarios; write a run folder and print the table.

    With --guidance the baseline flies a changed law (run.json records the changes), which
    `tornado report` names beside the unchanged baseline.
    """
    _check_workers(workers, physics)
    from tornadodrone.ekf import EkfPidBaseline

    _check_range("--episodes", episodes, 1, MAX_EPISODES)
    _check_range("--seed", seed, 0, SEED_MAX)
    make_world = _world_factory(physics, gui)
    profiles = _load_scenarios(scenario, controller, physics)
    _check_range("--seeds", seeds, 1, 64)
    changes = _guidance_changes(guidance or [])
    if changes:
        try:
            tuning = frozenset({"crazyflie_pid"})  # already applied to the fields it tunes
            profiles = [p.model_copy(update={"baseline": with_law_changes(p.baseline, changes, "baseline", tuning)})
                        for p in profiles]  # fmt: skip
        except ValueError as exc:
            _fail(str(exc))
    _run_and_print("baseline", profiles, lambda prof: (lambda n, dt: EkfPidBaseline(n, dt, prof.baseline)), out,
                   episodes, seed, {"physics": physics, "guidance_changes": changes}, make_world, force, workers,
                   seeds)  # fmt: skip


@app.command(name="eval")
def evaluate(
    policy: Annotated[
        Path | None, typer.Option(help="Actor file (.safetensors) from `tornado train`; default: the bundled agent.")
    ] = None,
    scenario: ScenarioOpt = None,
    episodes: EpisodesOpt = None,
    seed: SeedOpt = None,
    out: OutOpt = None,
    physics: PhysicsOpt = "numpy",
    gui: GuiOpt = False,
    force: ForceOpt = False,
    workers: WorkersOpt = 1,
    controller: ControllerOpt = None,
    zero_residual: Annotated[
        bool, typer.Option(help="Fly the agent's guidance law alone, its network's residual zeroed (residual agents).")
    ] = False,
    seeds: EvalSeedsOpt = 1,
    guidance: Annotated[
        list[str] | None,
        typer.Option(help="FIELD=VALUE: fly the agent's network on its guidance law with this field changed (an "
                     "ablation; repeat for several; null or a field's default switches a gate off).")
    ] = None,
) -> None:
    """Evaluate a trained policy (default: the bundled agent); write a run folder and print the table.

    With --zero-residual the same episodes fly the law alone, so `tornado report` of the two runs
    shows what the network adds; with --guidance they fly a changed law (an ablation), which the
    report compares with the unchanged agent.
    """
    _check_workers(workers, physics)
    from tornadodrone.policy import BUNDLED_POLICY, Agent, PolicyError

    _check_range("--episodes", episodes, 1, MAX_EPISODES)
    _check_range("--seed", seed, 0, SEED_MAX)
    _check_range("--seeds", seeds, 1, 64)
    policy = policy or BUNDLED_POLICY
    make_world = _world_factory(physics, gui)
    try:
        agent = Agent.load(policy)
        changes = _guidance_changes(guidance or [])
        agent = _changed_law(agent, changes, zero_residual)
        # fit refuses a scenario the agent cannot fly
        profiles = [agent.fit(prof) for prof in _load_scenarios(scenario, controller, physics)]
    except PolicyError as exc:
        _fail(str(exc))
    _run_and_print(
        "eval", profiles, lambda prof: (lambda n, dt: agent),
        out, episodes, seed, {"policy": str(policy), "physics": physics, "zero_residual": zero_residual,
                              "guidance_changes": changes}, make_world, force, workers, seeds,
    )  # fmt: skip


def _changed_law(agent: Agent, changes: dict[str, object], zero_residual: bool) -> Agent:
    """``agent`` on its law with ``changes`` (``--guidance``), its residual zeroed with ``--zero-residual``."""
    if changes:
        agent = agent.with_guidance(changes)
    return agent.law_only() if zero_residual else agent


def _guidance_changes(items: list[str]) -> dict[str, object]:
    """``["field=value", ...]`` -> ``{field: value}``: a number, or ``null`` (unset); exit 2 if malformed."""
    changes: dict[str, object] = {}
    for item in items:
        field, eq, text = item.partition("=")
        field, text = field.strip(), text.strip()
        if not eq or not field:
            _fail(f"--guidance {item!r}: write FIELD=VALUE (e.g. residual_xy_turn_window_s=0)")
        if field in changes:  # which one flies would be the order's accident
            _fail(f"--guidance {field}: given twice; give each field once")
        if text.lower() in ("null", "none"):
            changes[field] = None
            continue
        try:
            value = float(text)
        except ValueError:
            _fail(f"--guidance {field}: {text!r} is not a number or null")
        if not math.isfinite(value):
            _fail(f"--guidance {field}: {text!r} is not a finite number")
        changes[field] = value
    return changes


@app.command()
def calibrate(
    flights: Annotated[
        list[Path], typer.Argument(help="Flight logs in the NanoBench layout (.csv, .csv.gz), or folders of them.")
    ],
    realism: Annotated[
        str, typer.Option(help="The realism to compare (a name in profiles/realism/, or a .yaml of its fields); "
                               "with --fit, where the fit starts.")
    ] = "calibrated",
    fit: Annotated[bool, typer.Option(help="Fit the error terms to the flights and write realism.yaml.")] = False,
    repeats: Annotated[int, typer.Option(help="Simulated replays per flight, 1-64 (each its own seed).")] = 4,
    seed: Annotated[int, typer.Option(help=f"Seed of the replays, 0-{SEED_MAX}.")] = 0,
    out: OutOpt = None,
    force: Annotated[bool, typer.Option(help="Write into an existing calibration folder, replacing its own files.")] = (
        False
    ),
) -> None:
    """Replay real flights in the world and compare them, figure by figure; --fit fits the realism to them.

    Each flight's logged setpoints fly again from the real drone's state just after take-off.

    The table: medians over flights of tracking error, jitter, estimate error and lag, battery and landing offsets.
    """
    import yaml
    from pydantic import ValidationError

    from tornadodrone.calibration import fit as calib
    from tornadodrone.calibration.outputs import OUTPUT_ENTRIES, write_outputs
    from tornadodrone.profiles import RealismConfig, expand_realism, validation_problem

    _check_range("--repeats", repeats, 1, 64)
    _check_range("--seed", seed, 0, SEED_MAX)
    if realism.endswith((".yaml", ".yml")):
        fields = read_yaml_file(realism, "realism")
        if not isinstance(fields, dict):
            _fail(f"{realism}: a realism file is a mapping of env.realism fields")
    else:
        fields = realism
    try:
        start = RealismConfig.model_validate(expand_realism(fields))
    except ValidationError as exc:  # the field and what is wrong with it, as a profile's errors say them
        _fail(f"--realism {realism}: {validation_problem(exc)}")
    except (ValueError, yaml.YAMLError) as exc:
        _fail(f"--realism {realism}: {' '.join(str(exc).split()) or type(exc).__name__}")
    out = out or Path("runs") / f"calibrate-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and not out.is_dir():  # at once; prepare_output_folder's other checks follow the flights'
        _fail(f"{out}: exists and is not a folder")
    with _status("reading the flights ..."):
        loaded = calib.load_flights(flights)  # a bad log is refused before an output folder exists
    prepare_output_folder(out, force, owned=OUTPUT_ENTRIES)
    console.print(f"{len(loaded)} flights: {', '.join(f.name for f in loaded)}")
    result = None
    if fit:
        from rich.progress import BarColumn, TextColumn, TimeElapsedColumn

        columns = (TextColumn("fitting"), BarColumn(), TextColumn("{task.completed}/{task.total} replays"),
                   TextColumn("{task.fields[info]}"), TimeElapsedColumn())  # fmt: skip
        with make_progress(console, *columns, quiet=_QUIET["on"]) as bar:
            task = bar.add_task("fitting", total=1, info="")
            result = calib.fit(loaded, start, repeats=repeats, seed=seed,
                               on_progress=lambda d, t, w: bar.update(task, total=t, completed=d, info=w))  # fmt: skip
        comparison = result.comparison
    else:
        with _status(f"replaying {len(loaded)} flights x {repeats} ..."):
            comparison = calib.compare(loaded, start, repeats=repeats, seed=seed)
    run = {"command": "calibrate", "flights": [str(p) for p in flights], "flight_names": [f.name for f in loaded],
           "realism": comparison.realism.model_dump(mode="json"), "seed": seed, "repeats": repeats, "fit": fit,
           "version": tornadodrone.__version__}  # fmt: skip
    from tornadodrone.calibration.estimator import estimator_check

    check = estimator_check(loaded, comparison.realism.mocap_latency_s)
    write_outputs(out, comparison, {f.name: f.log for f in loaded}, run, result, check)
    table = Table(title=f"real against simulated (realism {comparison.realism.name})  ->  {out}")
    for col in ("figure", "unit", "real", "sim", "sim/real", "real mean 95% CI"):
        table.add_column(col, justify="left" if col in ("figure", "unit") else "right")
    for _, r in comparison.table.iterrows():
        lo, hi = r["real mean 95% CI low"], r["real mean 95% CI high"]
        ci = f"{lo:.2f}-{hi:.2f}" if lo == lo else ""
        table.add_row(r["figure"], r["unit"], f"{r['real']:.3g}", f"{r['sim']:.3g}", f"{r['sim/real']:.2f}", ci)
    console.print(table)
    med = check[["ours_vs_logged_xy_mm", "logged_lag_ms", "ours_lag_ms"]].median()
    console.print(f"our estimator on the logged IMU and Vicon ({1000 * comparison.realism.mocap_latency_s:.0f} ms "
                  f"mocap latency): {med['ours_vs_logged_xy_mm']:.1f} mm from the logged estimate; lag behind Vicon "
                  f"{med['ours_lag_ms']:.1f} ms, the logged one's {med['logged_lag_ms']:.1f} ms (medians)")  # fmt: skip
    if result is not None:
        console.print(f"fitted realism: {out / 'realism.yaml'}")


@app.command()
def report(
    runs: Annotated[list[Path], typer.Argument(help="Run folders from eval, baseline, train (and fly).")],
    out: Annotated[Path, typer.Option(help="Where the tables, figures and report.md go.")] = Path("report"),
    format: Annotated[str, typer.Option("--format", help="Comma-separated table formats: md, csv.")] = "md,csv",
    force: Annotated[
        bool, typer.Option(help="Write into an existing folder, first removing what an earlier report wrote there (its "
                           ".tornado-output.json lists it); other files stay.")
    ] = False,
) -> None:
    """Write the paper's tables (CSV, markdown), figures (PNG) and report.md from run folders."""
    from tornadodrone.errors import BadInputError
    from tornadodrone.report.build import build_report, output_entries
    from tornadodrone.report.sweep import build_sweep_report, is_sweep_folder

    owned = output_entries()
    refuse_output_over_inputs(out, runs)
    if out.exists() and (not out.is_dir() or (not force and any(out.iterdir()))):
        prepare_output_folder(out, force, owned=owned)  # refuses (a file, or an old report) untouched
    if len(runs) == 1 and is_sweep_folder(runs[0]):  # a `tornado sweep` folder
        prepare_output_folder(out, force, owned=owned)
        console.print(f"report: {build_sweep_report(runs[0], out)}")
        return
    try:
        with _counted("report", "items", "reading runs") as update:
            path = build_report(runs, out, tuple(f.strip() for f in format.split(",") if f.strip()),
                                lambda: prepare_output_folder(out, force, owned=owned), update)  # fmt: skip
    except BadInputError as exc:  # ReportError, RunFolderError, ProfileError
        _fail(str(exc))
    console.print(f"report: {path}")


@app.command()
def replay(
    run: Annotated[Path, typer.Argument(help="Run folder from eval, baseline or fly.")],
    scenario: Annotated[str, typer.Option(help="Scenario in the run (lmpl, spl-wd-8500, ...).")],
    episode: Annotated[int, typer.Option(help="Episode index (0-based, as in episodes.csv).")] = 0,
    out: Annotated[Path | None, typer.Option(help=".gif or .mp4 (default: RUN/replay_<scenario>_ep<k>.gif).")] = None,
    fps: Annotated[float, typer.Option(help="Frames per simulated second, 0.1-1000 (plays in real time).")] = 10.0,
    force: Annotated[bool, typer.Option(help="Overwrite an existing --out file.")] = False,
) -> None:
    """Watch an episode: a 3-D animation (drone, pad, impeller and wind arrows, time) from traces.npz."""
    from tornadodrone.report.replay import replay as write_replay
    from tornadodrone.report.runs import ReportError

    if not 0.1 <= fps <= 1000:  # also NaN and inf; below 0.1 a whole episode is one frame
        _fail(f"--fps: must be in 0.1-1000, got {fps}")
    if out is not None and out.is_file() and not force:  # the default name, in the run, is replay's own
        _fail(f"--out {out}: exists; pass --force to overwrite it, or choose another --out")
    try:
        with _counted("replay", "frames") as update:
            path = write_replay(run, scenario, episode, out, fps=fps, on_frame=update)
    except (ReportError, ProfileError) as exc:
        _fail(str(exc))
    console.print(f"replay: {path}")


REAL_MOCAP = tuple(t for t in get_args(MocapType) if t not in DRY_RUN_MOCAP)  # vicon, optitrack, qualisys


@app.command()
def fly(
    profile: Annotated[
        str | None,
        typer.Option(help="Flight profile: a .yaml path or an id in profiles/flight/ (./profiles, then shipped); "
                          "default: dry-run, or vicon (a real flight) when --pad names vicon, optitrack or qualisys."),
    ] = None,
    policy: Annotated[
        Path | None, typer.Option(help="Actor file; default: the profile's, else the bundled agent.")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Flight log folder (default: runs/fly-<time>).")] = None,
    pad: Annotated[
        str | None, typer.Option(help="Mocap for pad and drone: sim, vrpn, vicon, optitrack or qualisys.")
    ] = None,
    controller: Annotated[
        str | None,
        typer.Option(help="Onboard controller: crazyflie-pid (the firmware's; default) or dsl (dry runs only)."),
    ] = None,
    scenario: Annotated[
        str | None, typer.Option(help="Dry runs: the scenario whose world the emulator flies (default: the profile's).")
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option(help=f"Dry runs: the episode seed of the emulator's world, 0-{SEED_MAX} (default: the profile's)"),
    ] = None,
    zero_residual: Annotated[
        bool, typer.Option(help="Fly the agent's guidance law alone, its network's residual zeroed (residual agents).")
    ] = False,
    guidance: Annotated[
        list[str] | None,
        typer.Option(help="FIELD=VALUE: fly the agent's network on its guidance law with this field changed, as "
                     "`tornado eval --guidance` (repeat for several); the flight log records it.")
    ] = None,
) -> None:
    """Fly the agent on a Crazyflie through cflib; a profile with an `emulator` block is a dry run.

    Prints each flight event as it happens ("agent takes over": airborne, Ctrl-C lands). With
    --zero-residual or --guidance it flies the agent's law changed as `tornado eval` flies it,
    and run.json records the law.

    Exit codes: 0 landed on the pad, 1 ended without a landing (landed in place; also a non-finite
    agent target), 2 bad input (profile, policy, URI, fence, --out), 3 no Crazyflie within the
    connect deadline (or the link / emulator port could not be opened), 4 battery too low, 5 radio
    link lost, 6 mocap lost (landed), 7 geofence (landed; a start outside it: not armed), 8 tilt
    limit (motors stopped), 9 emergency stop, 130 interrupted (landed).
    """
    from tornadodrone.policy import BUNDLED_POLICY, Agent, PolicyError

    if profile is None:  # `tornado fly --pad vicon` means a real flight with that mocap system
        profile = "vicon" if pad in REAL_MOCAP else "dry-run"
    try:
        profile = resolve_profile(profile, "flight")
        prof = load_profile(profile)
    except ProfileError as exc:
        _fail(str(exc))
    if prof.flight is None:
        _fail(f"{profile}: no flight section")
    if (scenario is not None or seed is not None) and prof.flight.emulator is None:
        _fail(f"{profile}: --scenario and --seed set a dry run's world, and this profile flies a real Crazyflie")
    _check_range("--seed", seed, 0, SEED_MAX)
    changes = {"pad": pad, "controller": controller, "scenario": scenario, "seed": seed}
    if any(v is not None for v in changes.values()):
        from tornadodrone.profiles import parse_profile

        data = prof.model_dump(mode="json")
        if pad is not None:
            data["flight"]["mocap"]["type"] = pad
        if controller is not None:
            data["flight"]["controller"] = controller
        if scenario is not None:
            data["flight"]["emulator"]["scenario"] = scenario
        if seed is not None:
            data["flight"]["emulator"]["seed"] = seed
        given = " ".join(f"--{k} {v}" for k, v in changes.items() if v is not None)
        try:
            prof = parse_profile(data, f"{profile} with {given}")
        except ProfileError as exc:
            _fail(str(exc))
    path = policy or (Path(prof.flight.policy) if prof.flight.policy is not None else BUNDLED_POLICY)
    try:
        agent = _changed_law(Agent.load(path), _guidance_changes(guidance or []), zero_residual)
    except PolicyError as exc:
        _fail(str(exc))
    out = out or Path("runs") / f"fly-{time.strftime('%Y%m%d-%H%M%S')}"

    def on_event(t_s: float, what: str) -> None:  # one line per event, flushed: "agent takes over" = flying
        typer.echo(f"{t_s:7.2f} s  {what}")
        sys.stdout.flush()

    from tornadodrone.link.flight import fly_profile  # cflib, pandas, the world: not for a bad profile

    try:  # bad input fails its checks before "flying": one line, nothing started, no run folder
        log = fly_profile(prof, agent, out, on_event=on_event,
                          on_checked=lambda: typer.echo(f"flying {prof.flight.uri} ..."))  # fmt: skip
    except TornadoError as exc:
        started = not isinstance(exc, BadInputError)  # bad input: the run.json there, if any, is another run's
        logged = f" (flight log: {out})" if started and (out / "run.json").is_file() else ""
        _error(f"{exc}{logged}")
        raise typer.Exit(int(exc.exit_code)) from None
    td = log.touchdown
    where = f", {td['offset_cm']:.1f} cm from the pad centre at {td['speed_mps']:.2f} m/s" if td else ""
    console.print(f"{log.outcome}: {log.reason}{where}; setpoints {log.setpoint_rate_hz():.1f} Hz, "
                  f"loop jitter p99 {log.jitter_ms()['p99']:.1f} ms")  # fmt: skip
    console.print(f"flight log: {out}")
    raise typer.Exit(int(log.exit_code))


@app.command()
def emulate(
    profile: Annotated[
        str, typer.Option(help="Profile with an `emulate` section: a .yaml path or an id in profiles/flight/.")
    ] = "emulator",
    port: Annotated[int | None, typer.Option(help="UDP port (default: the profile's, 19850).")] = None,
    scenario: Annotated[
        str | None, typer.Option(help="Scenario whose world the drone flies in, its pad included (unless --no-pad).")
    ] = None,
    pad: Annotated[
        bool | None,
        typer.Option("--pad/--no-pad", help="Fly the scenario's pad (a 0.5 m cube), or a 2 cm tile at rest in its "
                     "place (the default profile's, so programs flying around the origin meet nothing)."),
    ] = None,
    controller: Annotated[
        str | None, typer.Option(help="Onboard controller: crazyflie-pid (the firmware's, default) or dsl.")
    ] = None,
    vrpn: Annotated[bool, typer.Option(help="Publish drone and pad over VRPN (build/vrpn/vrpn_feeder).")] = False,
    state: Annotated[
        Path | None,
        typer.Option(help="JSON file keeping the EEPROM (radio configuration), the stored params and the stored "
                     "lighthouse geometry and calibration across restarts, as a power-cycled Crazyflie keeps them; "
                     "created on the first change."),
    ] = None,
    deck: Annotated[
        list[str] | None,
        typer.Option(metavar="<name>",
                     help=f"A deck present besides the profile's (the default's: {', '.join(EmulateConfig().decks)}), "
                     "by its firmware name: deck.NAME reads 1, with its params, logs and memories; "
                     "repeatable, e.g. --deck bcAI --deck bcColorLedBot."),
    ] = None,
) -> None:
    """Serve an emulated Crazyflie that unmodified cflib programs fly (URI udp://HOST:PORT) until Ctrl-C.

    Prints "ready: URI" once it listens, then a status line (client, flight state, packets,
    garbage). The default world has a clear floor; `--scenario lmpl` flies LMPL's moving pad.

    Exit codes: 0 stopped by Ctrl-C / SIGTERM; 2 bad profile, option or busy port.
    """
    from tornadodrone.link.emulate import load_emulate_config, serve

    if pad is None and scenario is not None:
        pad = True  # asking for a scenario's world asks for its pad
    if port is not None:  # an option's error names the option, not the profile it overrides
        _check_range("--port", port, 0, 65535)
    if controller is not None and controller not in ("crazyflie-pid", "dsl"):
        _fail(f"--controller {controller}: not an onboard controller (crazyflie-pid or dsl)")
    overrides = {"port": port, "scenario": scenario, "controller": controller, "pad": pad}
    try:
        cfg = load_emulate_config(resolve_profile(profile, "flight"), overrides, vrpn=vrpn)
        if deck:
            cfg = cfg.model_copy(update={"decks": tuple(dict.fromkeys([*cfg.decks, *deck]))})
        code = serve(cfg, state_path=state)
    except ProfileError as exc:
        _fail(str(exc))
    except (ValueError, FileNotFoundError) as exc:
        _fail(f"emulate: {exc}")
    except OSError as exc:
        _fail(f"emulate: cannot listen on udp://{cfg.host}:{cfg.port} ({exc.strerror})")
    raise typer.Exit(code)


@app.command(name="train")
def train_cmd(
    profile: Annotated[
        str | None,
        typer.Option(help="Training profile: a .yaml path or an id in profiles/train/ (./profiles, then the shipped "
                     "ones; default: tornado; --resume: the run's)."),
    ] = None,
    steps: Annotated[
        int | None, typer.Option(help=f"Total env steps, 1-{MAX_TRAIN_STEPS:.0e} (default: the profile's train.steps).")
    ] = None,
    seed: Annotated[int | None, typer.Option(help=f"Seed, 0-{SEED_MAX} (default: the profile's).")] = None,
    seeds: Annotated[
        int, typer.Option(help="Train this many seeds (the first is --seed or the profile's, then the next ones) into "
                          "OUT/seed-<S>/, and write the seeds table OUT/seeds.md and seeds.csv.")
    ] = 1,
    eval_episodes: Annotated[
        int | None, typer.Option(help=f"Episodes per scenario of the evaluation after training, over the ten table "
                                 f"scenarios on evaluation seed 101; 0-{MAX_EPISODES}, 0 for none (default: the "
                                 f"profile's train.final_eval_episodes, 500).")
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="New training run folder, empty or missing (default: runs/train-<time>).")
    ] = None,
    resume: Annotated[
        Path | None, typer.Option(help="Continue the killed or finished run in this folder (same profile and seed).")
    ] = None,
) -> None:
    """Train the TD3 landing agent, evaluate it and write its model card: the whole recipe.

    A run folder ends with agent.safetensors (the actor at the end of training), evaluation/ (an
    eval run of it over the ten table scenarios on seed 101, which training never used),
    results.csv with the success bars, and MODEL_CARD.md. Copy the agent and its card into
    tornadodrone/policies/ to bundle them (`make bundle RUN=...`).
    """
    from tornadodrone.policy.recipe import chosen_seed, seeds_markdown, seeds_table

    _check_range("--steps", steps, 1, MAX_TRAIN_STEPS)
    _check_range("--seed", seed, 0, SEED_MAX)
    _check_range("--seeds", seeds, 1, 64)
    _check_range("--eval-episodes", eval_episodes, 0, MAX_EPISODES)
    if resume is not None:
        if out is not None and out.resolve() != resume.resolve():
            _fail(f"--out {out} with --resume {resume}: a resumed run stays in its folder (give --resume alone)")
        if seeds != 1:
            _fail(f"--seeds {seeds} with --resume: resume one seed's run folder at a time (--resume OUT/seed-<S>)")
        prof, out = (_training_profile(profile) if profile is not None else None), resume
        _train_one(prof, out, steps, seed, True, eval_episodes)
        return
    prof = _training_profile("tornado" if profile is None else profile)
    out = out or Path("runs") / f"train-{time.strftime('%Y%m%d-%H%M%S')}"
    first = prof.seed if seed is None else seed
    if seeds == 1:
        _train_one(prof, out, steps, first, False, eval_episodes)
        return
    if first + seeds - 1 > SEED_MAX:
        _fail(f"--seed {first} with --seeds {seeds}: the last seed would pass {SEED_MAX}")
    prepare_output_folder(out, advice="give a new --out")
    tables = {}
    for s in range(first, first + seeds):
        console.print(f"seed {s} ({s - first + 1} of {seeds}) -> {out / f'seed-{s}'}")
        tables[s] = _train_one(prof, out / f"seed-{s}", steps, s, False, eval_episodes)
    if any(t is None for t in tables.values()):
        console.print(f"no seeds table without an evaluation (--eval-episodes 0); runs: {out}")
        return
    table = seeds_table(tables)
    best, why = chosen_seed(tables)
    table.to_csv(out / "seeds.csv", index=False)
    (out / "seeds.md").write_text(seeds_markdown(table) + f"\nTo bundle: {why}.\n")
    console.print(seeds_markdown(table))
    console.print(f"to bundle: {why}: make bundle RUN={out / f'seed-{best}'}")
    console.print(f"seeds table: {out / 'seeds.md'}")


def _train_one(prof, out: Path, steps, seed, resume: bool, eval_episodes: int):
    """Train one seed, then evaluate its chosen actor and write its card; the results table.

    A stdout that fails on the way (``tornado train | head``) stops the output, not the work: training,
    the evaluation and the card are finished and written, and then the failure is raised (exit 74).
    """
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from tornadodrone.policy.recipe import REPORT_SEED, finish_run, results_markdown
    from tornadodrone.policy.train import train

    failed: list[OSError] = []

    def tolerant(show: Callable[..., object]) -> Callable[..., None]:
        def call(*args: object, **kwargs: object) -> None:
            if not failed:
                try:
                    show(*args, **kwargs)
                except OSError as exc:  # a closed or full stdout: keep working, say it at the end
                    failed.append(exc)

        return call

    say = tolerant(console.print)
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed:,}/{task.total:,} steps"),
               TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn())  # fmt: skip
    with make_progress(console, *columns, quiet=_QUIET["on"]) as bar:
        task = bar.add_task("training", total=steps or (prof.train.steps if prof else 0), info="")  # 0: set by p
        update = tolerant(bar.update)

        def on_progress(p) -> None:
            info = (f"{p.steps_per_s:,.0f} steps/s  {p.phase}  reward {p.mean_reward:.1f}  "
                    f"success {p.success_rate:.0%}  last eval {p.eval_success:.0%}")  # fmt: skip
            update(task, total=p.total, completed=p.steps, info=info)

        result = train(prof, out, steps=steps, seed=seed, resume=resume, on_progress=on_progress)
        update(task, completed=result.steps, info="")
    say(f"{result.steps:,} steps in {result.wall_s / 60:.1f} min; best training-time eval success "
        f"{result.best_eval_success:.1%}")  # fmt: skip
    episodes = load_profile(out / "profile.yaml").train.final_eval_episodes if eval_episodes is None else eval_episodes
    eval_columns = (TextColumn("{task.description:20s}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} steps"), TimeElapsedColumn())  # fmt: skip
    with make_progress(console, *eval_columns, quiet=_QUIET["on"], transient=True) as bar:
        tasks: dict[str, int] = {}

        def show_step(name: str, t: int, total: int) -> None:
            if name not in tasks:
                tasks[name] = bar.add_task(f"evaluating {name}", total=total)
            bar.update(tasks[name], completed=t)

        t0 = time.perf_counter()
        table = finish_run(out, episodes, REPORT_SEED, tolerant(show_step))
    if table is not None:
        say(f"the agent over the table scenarios, {episodes} episodes each, seed {REPORT_SEED} "
            f"({time.perf_counter() - t0:.0f} s):")  # fmt: skip
        say(results_markdown(table))
    say(f"agent: {out / 'agent.safetensors'}; card: {out / 'MODEL_CARD.md'}"
        + (f"; eval run: {out / 'evaluation'}" if table is not None else ""))  # fmt: skip
    if failed:
        raise failed[0]
    return table


@app.command()
def sweep(
    profile: Annotated[
        Path | None, typer.Option(help="Sweep profile: a .yaml path or a shipped id (seeds, search, agent).")
    ] = None,
    address: Annotated[
        str | None, typer.Option(help="Ray cluster: auto, or ray://HOST:10001 (default: a local Ray, started here).")
    ] = None,
    resume: Annotated[Path | None, typer.Option(help="Resume the killed sweep in this folder.")] = None,
    out: Annotated[Path | None, typer.Option(help="Sweep folder (default: runs/sweep-<name>-<time>).")] = None,
) -> None:
    """Train seeds and hyperparameter searches as Ray Tune trials; write the sweep's tables and best actor."""
    from tornadodrone.sweep.cluster import shutdown
    from tornadodrone.sweep.config import load_sweep_profile

    if (profile is None) == (resume is None):
        _fail("give --profile PATH for a new sweep or --resume DIR to continue one")
    if profile is not None:
        load_sweep_profile(profile)  # validate before Ray starts
    from tornadodrone.sweep.run import run_sweep  # Ray Tune, pandas, scipy: not for a refused profile
    try:
        summary = run_sweep(profile, out, address, resume, log=typer.echo)
    finally:
        shutdown()
    best = summary.get("best")
    if best:
        typer.echo(f"best trial {best['trial']} (seed {best['seed']}): final eval success "
                   f"{best['final_success']:.1%}; actor {summary['folder']}/best.safetensors")  # fmt: skip
    typer.echo(f"{summary['finished']}/{summary['trials']} trials finished; sweep folder: {summary['folder']}")


def _reflow_help() -> None:
    """Each command's docstring as its help, every paragraph one line: Typer's rich help keeps a
    docstring's line breaks, so a paragraph wrapped at 100 columns would break mid-sentence on
    any other terminal width; rewrapped, it fits the terminal."""
    for info in app.registered_commands:
        if info.help is None and info.callback is not None and info.callback.__doc__:
            paragraphs = inspect.cleandoc(info.callback.__doc__).split("\n\n")
            info.help = "\n\n".join(" ".join(p.split()) for p in paragraphs)


_reflow_help()

if __name__ == "__main__":
    app(prog_name="tornado")
