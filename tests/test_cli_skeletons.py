"""The batch command's rotation space, up axis and feet, and the lines it prints when a stage
cannot run."""

import json

import pytest

from pca_blend.core.io.bvh import write_bvh
from test_cli import assert_bad_input, run_command

pytestmark = pytest.mark.blender


def _report(samples, tmp_path, *extra):
    report = tmp_path / "report.json"
    result = run_command([samples[0], samples[1], "-o", tmp_path / "out.bvh", "--report", report, *extra], tmp_path)
    assert result.returncode == 0, result.stderr
    return result, json.loads(report.read_text())


def test_the_report_names_the_space_the_up_axis_the_motion_root_and_the_checks(samples, tmp_path):
    _, report = _report(samples, tmp_path)
    assert (report["space"], report["up"], report["motion_root"]) == ("tangent", "y", "Hips")
    figures = report["figures"]
    assert figures["pops"]["count"] == 0 and "hinges" in figures and "foot_lock" in figures
    assert report["input_spikes"] == [] and report["euler_warnings"] == []


def test_space_up_and_feet_reach_the_blend(samples, tmp_path):
    _, report = _report(samples, tmp_path, "--space", "euler", "--up", "y", "--feet", "LeftFoot,RightFoot")
    assert report["space"] == "euler" and report["up"] == "y"
    assert report["figures"]["foot_lock"]["knee_speed_max_deg_per_s"] > 0


def test_feet_that_are_not_joints_are_bad_input_before_any_work(samples, tmp_path):
    result = run_command([samples[0], samples[1], "-o", tmp_path / "out.bvh", "--feet", "LeftHeel,RightFoot"],
                         tmp_path)
    assert_bad_input(result, tmp_path, "LeftHeel")
    assert "import" not in result.stderr  # refused in the read stage


def test_an_unknown_up_axis_is_bad_input(samples, tmp_path):
    result = run_command([samples[0], samples[1], "-o", tmp_path / "out.bvh", "--up", "x"], tmp_path)
    assert_bad_input(result, tmp_path, "--up")


def test_stages_that_cannot_run_are_said_on_stderr(tmp_path):
    from test_blend import walk  # four joints and no legs: no feet, so no cycles and no foot lock

    paths = []
    for seed, name in ((1, "a"), (2, "b")):
        paths.append(tmp_path / f"{name}.bvh")
        write_bvh(walk(120, seed, name=name), paths[-1])
    report = tmp_path / "report.json"
    result = run_command([paths[0], paths[1], "-o", tmp_path / "out.bvh", "--report", report], tmp_path)
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if line.startswith("pca_blend: warning:")]
    assert any("foot lock" in line and "skipped" in line for line in warnings), result.stderr
    assert any("resampling" in line for line in warnings), result.stderr
    assert set(json.loads(report.read_text())["notes"]) == {line.split("warning: ", 1)[1] for line in warnings}
