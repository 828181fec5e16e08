"""Without the ``sweep`` extra, `tornado sweep` and `--workers` say how to install it in one line (exit 2).

The missing module is simulated: ``sys.modules[name] = None`` makes ``import name`` raise
``ModuleNotFoundError`` as if it were not installed, whether or not it was imported before.
"""

import sys

import pytest
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.errors import BadInputError, ExitCode, MissingExtraError
from tornadodrone.sweep.cluster import SWEEP_INSTALL, connect, require_extra, shutdown
from tornadodrone.sweep.config import load_sweep_profile
from tornadodrone.sweep.run import require_sweep_extra

INSTALL = "pip install 'tornadodrone[sweep]'"


def block(monkeypatch, package: str) -> None:
    """Make ``package`` and every submodule of it already imported look uninstalled."""
    for name in [n for n in sys.modules if n == package or n.startswith(f"{package}.")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setitem(sys.modules, package, None)


def one_line_error(result) -> str:
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert result.exit_code == ExitCode.BAD_INPUT, result.output
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def test_the_install_command_is_the_extra_of_pyproject():
    assert SWEEP_INSTALL == INSTALL


def test_a_missing_module_is_a_bad_input_error_naming_the_install(monkeypatch):
    block(monkeypatch, "ray")
    with pytest.raises(MissingExtraError) as caught:
        require_extra("ray", "tornado sweep")
    err = caught.value
    assert isinstance(err, BadInputError) and err.exit_code == ExitCode.BAD_INPUT == 2
    message = str(err)
    assert len(message.splitlines()) == 1
    assert message.startswith("tornado sweep needs the sweep extra") and "ray is not installed" in message
    assert message.endswith(INSTALL)
    with pytest.raises(MissingExtraError, match=r"ray is not installed"):
        require_extra("ray.tune", "tornado sweep")  # a submodule names the package that is missing


def test_connect_without_ray_names_its_caller_and_shutdown_is_a_no_op(monkeypatch):
    block(monkeypatch, "ray")
    with pytest.raises(MissingExtraError, match=r"^--workers 2 needs the sweep extra \(ray is not installed\)"):
        connect(num_cpus=2, needed_by="--workers 2")
    shutdown()  # nothing to stop, and no import of the missing module


def test_an_optuna_search_without_optuna_is_refused_before_ray_starts(monkeypatch):
    pytest.importorskip("ray.tune")  # the extra minus optuna: the check must name optuna
    block(monkeypatch, "optuna")
    search, _ = load_sweep_profile("search")  # the shipped TPE search
    assert search.search.method == "optuna"
    with pytest.raises(MissingExtraError, match=r"search.method optuna\) needs the sweep extra \(optuna is not"):
        require_sweep_extra(search)
    seeds, _ = load_sweep_profile("seeds")  # a grid needs no optuna
    require_sweep_extra(seeds)


def test_sweep_without_ray_is_one_line_exit_2_and_makes_no_folder(monkeypatch, tmp_path):
    block(monkeypatch, "ray")
    out = tmp_path / "sweep"
    res = CliRunner().invoke(app, ["sweep", "--profile", "seeds", "--out", str(out)])
    line = one_line_error(res)
    assert line == f"error: tornado sweep needs the sweep extra (ray is not installed): {INSTALL}"
    assert not out.exists()


@pytest.mark.parametrize("command", ["eval", "baseline"])
def test_workers_without_ray_is_one_line_exit_2(monkeypatch, tmp_path, command):
    block(monkeypatch, "ray")
    args = [command, "--scenario", "spl", "--episodes", "2", "--workers", "2", "--out", str(tmp_path / "run")]
    line = one_line_error(CliRunner().invoke(app, args))
    assert line == f"error: --workers 2 needs the sweep extra (ray is not installed): {INSTALL}"
