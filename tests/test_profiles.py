"""Profiles: the shipped default is the code's default; bad profiles fail with one line, exit 2."""

from pathlib import Path

import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.profiles import EnvConfig, ProfileError, load_profile, resolve_profile

ROOT = Path(__file__).resolve().parents[1]


def test_default_profile_documents_the_defaults():
    assert load_profile(ROOT / "profiles" / "default.yaml").env == EnvConfig()


@pytest.mark.parametrize(
    "text, field",
    [
        ("env:\n  pad:\n    speed_mps: fast\n", "env.pad.speed_mps"),
        ("env:\n  padd: {}\n", "env.padd"),
        ("env:\n  policy_hz: 500\n", "policy_hz"),
        ("env:\n  controller: crazyflie-pid\n  physics_hz: 240\n", "physics_hz a multiple of 500"),
        ("env:\n  pad:\n    segment_s: [4, 1]\n", "segment_s"),
        ("env: [1, 2\n", "not valid YAML at line"),
        ("train:\n  curriculum: {full_at: 0}\n", "train.curriculum.full_at"),
        ("train:\n  curriculum: {radius_m: [0.2, 0.1]}\n", "train.curriculum"),
    ],
)
def test_bad_profile_names_file_and_field(tmp_path, text, field):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ProfileError) as exc:
        load_profile(path)
    msg = str(exc.value)
    assert str(path) in msg and field in msg and "\n" not in msg


def test_cli_check_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("env:\n  wind:\n    impeller:\n      rpm: -5\n")
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exit_code == 2
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "env.wind.impeller.rpm" in lines[0] and "Traceback" not in result.output


def test_cli_check_writes_resolved_profile(tmp_path):
    out = tmp_path / "resolved.yaml"
    result = CliRunner().invoke(app, ["check", str(ROOT / "profiles" / "default.yaml"), "--resolved", str(out)])
    assert result.exit_code == 0, result.output
    assert load_profile(out).env == EnvConfig()


@pytest.mark.parametrize("fault", [{"mocap_omit_pad": True}, {"mocap_freeze_after_s": 2.0}])
def test_the_vrpn_feeders_faults_need_a_vrpn_dry_run(fault):
    from tornadodrone.profiles import FlightConfig

    sim = load_profile(resolve_profile("dry-run", "flight")).flight.model_dump()
    sim["emulator"]["faults"].update(fault)
    with pytest.raises(ValidationError, match="the VRPN feeder's faults: set mocap.type vrpn \\(it is sim\\)"):
        FlightConfig.model_validate(sim)
    vrpn = load_profile(resolve_profile("dry-run-vrpn", "flight")).flight.model_dump()
    vrpn["emulator"]["faults"].update(fault)
    assert FlightConfig.model_validate(vrpn).emulator.faults.model_dump(include=set(fault)) == fault


def test_a_vrpn_dry_run_needs_noise_on_its_poses():
    from tornadodrone.profiles import FlightConfig

    vrpn = load_profile(resolve_profile("dry-run-vrpn", "flight")).flight.model_dump()
    vrpn["mocap"]["noise_m"] = 0.0
    with pytest.raises(ValidationError, match="a VRPN dry run needs mocap.noise_m above 0"):
        FlightConfig.model_validate(vrpn)


def test_emulate_publishing_vrpn_needs_noise_on_its_poses_from_the_profile_or_with_the_vrpn_option(tmp_path):
    from tornadodrone.link.emulate import load_emulate_config

    quiet = tmp_path / "quiet.yaml"
    quiet.write_text("emulate:\n  vrpn: {noise_m: 0.0}\n")
    assert load_emulate_config(quiet, {}).vrpn.noise_m == 0.0  # not publishing: nothing to repeat
    with pytest.raises(ProfileError, match="emulate.vrpn: noise_m must be above 0 with VRPN on"):
        load_emulate_config(quiet, {}, vrpn=True)  # tornado emulate --vrpn
    quiet.write_text("emulate:\n  vrpn: {noise_m: 0.0, enabled: true}\n")
    with pytest.raises(ProfileError, match="noise_m must be above 0"):
        load_emulate_config(quiet, {})
    assert load_emulate_config(None, {}, vrpn=True).vrpn.enabled  # the defaults publish with noise
