"""Profile ids resolve when a command runs: ``./profiles`` first, then the profiles shipped in the package."""

from pathlib import Path

import pytest

from tornadodrone.profiles import (
    SCENARIOS,
    ProfileError,
    bundled_profiles,
    load_profile,
    resolve_profile,
    resolve_scenarios,
)

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_profiles_are_the_repository_folder():
    shipped = bundled_profiles()
    for name in SCENARIOS:
        assert (shipped / "scenarios" / f"{name}.yaml").read_text() == (ROOT / "profiles" / "scenarios" /
                                                                         f"{name}.yaml").read_text()  # fmt: skip


def test_lookup_follows_the_current_directory_at_call_time(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # after import: an import-time folder list would miss this
    assert str(resolve_scenarios("spl")[0]) == str(bundled_profiles() / "scenarios" / "spl.yaml")
    local = tmp_path / "profiles" / "scenarios" / "spl.yaml"
    local.parent.mkdir(parents=True)
    local.write_text("name: LOCAL-SPL\n")
    assert resolve_scenarios("spl")[0] == tmp_path / "profiles" / "scenarios" / "spl.yaml"
    assert load_profile(resolve_scenarios("spl")[0]).name == "LOCAL-SPL"
    assert load_profile(resolve_scenarios("lmpl")[0]).name == "LMPL"  # the others still come from the package


def test_ids_of_each_kind_and_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_profile(resolve_profile("tornado", "train")).name == "tornado"
    assert load_profile(resolve_profile("dry-run", "flight")).flight is not None
    assert load_profile(resolve_profile("default")).env is not None
    assert load_profile(resolve_profile("scenarios/ctl")).name == "CTL"
    mine = tmp_path / "mine.yaml"
    mine.write_text("name: mine\n")
    assert resolve_profile(str(mine), "train") == mine


@pytest.mark.parametrize(
    "name, kind, message",
    [
        ("nope", "train", "nope: no such train profile (known: paper-td3, pure-drl, tornado"),
        ("nope", "flight", "known: dry-run, dry-run-vrpn, emulator, vicon"),
        ("missing.yaml", "train", "missing.yaml: no such profile file"),
    ],
)
def test_unknown_ids_name_the_known_ones(tmp_path, monkeypatch, name, kind, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ProfileError, match=None) as exc:
        resolve_profile(name, kind)
    assert message in str(exc.value) and "\n" not in str(exc.value)
