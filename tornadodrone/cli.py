"""The ``tornado`` command line: thin wrappers that parse, call the library, print.

Exit codes: 0 success; 2 bad input (a profile with a wrong field, an unreadable file).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from tornadodrone.profiles import ProfileError, dump_profile, load_profile

app = typer.Typer(
    help="TornadoDrone: land a Crazyflie on a moving, windy platform.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
EXIT_BAD_INPUT = 2


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    typer.echo(f"error: {message}", err=True)  # plain echo: one line, never re-wrapped
    raise typer.Exit(code)


@app.command()
def check(
    profile: Annotated[Path, typer.Argument(help="YAML profile to validate.")],
    resolved: Annotated[Path | None, typer.Option(help="Also write the profile with every default filled in.")] = None,
) -> None:
    """Validate a profile; print its name and task, or one line naming the bad field (exit 2)."""
    try:
        prof = load_profile(profile)
    except ProfileError as exc:
        _fail(str(exc))
    env = prof.env
    console.print(
        f"{profile}: ok — '{prof.name}', pad {'/'.join(env.pad.motions)}, "
        f"impeller {env.wind.impeller.rpm:.0f} rpm, training wind {'on' if env.wind.training else 'off'}, "
        f"{env.policy_hz} Hz policy over {env.physics_hz} Hz physics"
    )
    if resolved is not None:
        dump_profile(prof, resolved)


@app.command()
def bench(quick: Annotated[bool, typer.Option(help="Fewer repeats, for a smoke run.")] = False) -> None:
    """Measure world throughput (drone-physics-steps/s, PID in the loop) and VecEnv env-steps/s."""
    from tornadodrone.bench import run_all

    with console.status("benchmarking (numba compiles on first use)..."):
        results = run_all(quick=quick)
    table = Table(title="TornadoDrone throughput (medians)")
    for col in ("what", "N", "rate", "unit"):
        table.add_column(col, justify="right" if col in ("N", "rate") else "left")
    for r in results:
        table.add_row(r.name, str(r.n), f"{r.rate:,.0f}", r.unit)
    console.print(table)


if __name__ == "__main__":
    app()
