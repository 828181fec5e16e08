"""The README's commands from a built wheel, installed into its own folder and run from an empty one.

Builds the wheel from a copy of this source tree (tracked and untracked-not-ignored files),
installs it with ``pip install --no-deps --target`` (the dependencies come from the running
interpreter), and runs every command in a fresh empty working directory, so nothing can be
found through the current directory or the repository.
"""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("wheel")]  # one worker builds the wheel, once


def _copy_source(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True)
    if files.returncode != 0:  # not a git checkout (an sdist): copy what a clone would hold
        ignore = shutil.ignore_patterns(".venv", "build", "runs", "*.egg-info", "__pycache__", ".git")
        shutil.copytree(ROOT, dst, symlinks=True, ignore=ignore)
        return
    for rel in files.stdout.splitlines():
        src, out = ROOT / rel, dst / rel
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the working tree
        out.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), out)
        else:
            shutil.copy2(src, out)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = tmp_path_factory.mktemp("wheel")
    src, wheels, site = root / "src", root / "wheels", root / "site"
    _copy_source(src)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels), str(src)], check=True,
                   timeout=300, capture_output=True)  # fmt: skip
    (wheel,) = wheels.glob("tornadodrone-*.whl")
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)], check=True, timeout=300,
                   capture_output=True)  # fmt: skip
    _share_compiled_kernels(site / "tornadodrone")
    return wheel, site


def _share_compiled_kernels(installed: Path) -> None:
    """Copy the checkout's numba cache (``make numba-warm-eval``) beside the installed sources.

    numba (0.68 here) keys a cached kernel by its module, name, line, bytecode and a hash of the
    source file's contents, not by its path, so the installed copy of the same sources loads these
    instead of compiling them again (34 s of CPU). An entry whose source differs, or a numba that
    stamps sources by time, ignores them and compiles.
    A cold compile is what ``make numba-warm-eval`` runs before pytest, and where the cache goes
    when the install is read-only is test_hardening's; this module is about what the wheel ships.
    """
    package = ROOT / "tornadodrone"
    for cached in package.rglob("__pycache__/*.nb[ic]"):
        out = installed / cached.relative_to(package)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(cached, out)


def _run(site: Path, cwd: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site), "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "tornadodrone", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)  # fmt: skip


def test_wheel_ships_the_profiles_and_the_agent(installed):
    wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = ("profiles_data/default.yaml", "profiles_data/scenarios/lmpl.yaml", "profiles_data/train/tornado.yaml",
               "profiles_data/flight/dry-run.yaml", "policies/tornado.safetensors", "env/assets/cf2x.urdf")  # fmt: skip
    for rel in shipped:
        assert f"tornadodrone/{rel}" in names, rel
    scenarios = sum(n.startswith("tornadodrone/profiles_data/scenarios/") for n in names)
    assert scenarios == len(list((ROOT / "profiles" / "scenarios").glob("*.yaml"))) >= 8


def test_sdist_then_wheel_keeps_the_profiles(installed, tmp_path):
    src = tmp_path / "src"
    _copy_source(src)
    build = "from setuptools.build_meta import build_sdist; import sys; print(build_sdist(sys.argv[1]))"
    res = subprocess.run([sys.executable, "-c", build, str(tmp_path / "sdist")], cwd=src, capture_output=True,
                         text=True, timeout=300, check=True)  # fmt: skip
    sdist = tmp_path / "sdist" / res.stdout.strip().splitlines()[-1]
    shutil.unpack_archive(sdist, tmp_path / "unpacked")
    (tree,) = (tmp_path / "unpacked").iterdir()
    assert (tree / "tornadodrone" / "profiles_data" / "scenarios" / "lmpl.yaml").is_file()  # a real file in the sdist
    subprocess.run([sys.executable, "-m", "pip", "-q", "wheel", "--no-deps", "--no-build-isolation", "-w",
                    str(tmp_path / "w"), str(tree)], check=True, timeout=300, capture_output=True)  # fmt: skip
    (wheel,) = (tmp_path / "w").glob("*.whl")
    shipped = sum(n.startswith("tornadodrone/profiles_data/") for n in zipfile.ZipFile(wheel).namelist())
    assert shipped == len(list((ROOT / "profiles").rglob("*.yaml")))


def test_readme_commands_run_from_an_empty_folder(installed, tmp_path):
    _, site = installed
    work = tmp_path / "empty"
    work.mkdir()
    where = _run(site, work, "--version")
    assert where.returncode == 0 and where.stdout.startswith("tornado "), where.stderr
    probe = subprocess.run([sys.executable, "-c", "import tornadodrone; print(tornadodrone.__file__)"], cwd=work,
                           env={**os.environ, "PYTHONPATH": str(site)}, capture_output=True, text=True)  # fmt: skip
    assert probe.stdout.strip().startswith(str(site)), probe.stdout  # the installed copy, not the repository
    steps = [
        (["check", "default"], 0),
        (["check", "scenarios/lmpl", "--resolved", "lmpl-resolved.yaml"], 0),
        (["eval", "--scenario", "spl", "--episodes", "2", "--out", "runs/eval"], 0),
        (["baseline", "--scenario", "spl", "--episodes", "2", "--out", "runs/baseline"], 0),
        (["train", "--steps", "320", "--eval-episodes", "4", "--out", "runs/train"], 0),
        (["fly", "--out", "runs/fly"], 0),
        (["replay", "runs/eval", "--scenario", "spl", "--episode", "1", "--out", "ep.gif"], 0),
        (["report", "runs/eval", "runs/baseline", "runs/train", "--out", "report"], 0),
    ]
    for args, code in steps:
        res = _run(site, work, *args)
        assert res.returncode == code, f"tornado {' '.join(args)}: exit {res.returncode}\n{res.stderr[-3000:]}"
        assert "Traceback" not in res.stderr, res.stderr[-3000:]
    written = ("lmpl-resolved.yaml", "runs/eval/spl/episodes.csv", "runs/baseline/run.json",
               "runs/train/final.safetensors", "runs/fly/run.json", "ep.gif", "report/report.md", "report/results.csv")
    for rel in written:
        assert (work / rel).is_file(), rel
    assert not (work / "profiles").exists()  # nothing was looked up in (or written to) ./profiles


def test_local_profiles_folder_shadows_the_shipped_one(installed, tmp_path):
    _, site = installed
    (tmp_path / "profiles" / "scenarios").mkdir(parents=True)
    (tmp_path / "profiles" / "scenarios" / "spl.yaml").write_text("name: MY-SPL\nenv:\n  episode_s: 1.0\n")
    res = _run(site, tmp_path, "check", "scenarios/spl")
    assert res.returncode == 0 and "MY-SPL" in res.stdout
    missing = _run(site, tmp_path, "train", "--profile", "nope", "--steps", "10")
    assert missing.returncode == 2 and "nope: no such train profile" in missing.stderr
    assert "paper-td3" in missing.stderr and "Traceback" not in missing.stderr
