"""Head motion on a skeleton that has none of its joints: generate says so instead of nothing."""

from __future__ import annotations

from ict_heads import SINGLE, ict_path

from diviseme.console import main as cli


def test_when_no_head_motion_joint_is_on_the_skeleton_then_generate_warns_naming_both(
        shared_data, repo_root, tmp_path, capsys):
    head = ict_path(shared_data, SINGLE)  # Blender's shape-key skeleton: one joint, joint1
    line = repo_root / "sample_stages/shots/affluence/input.json"
    assert cli(["generate", str(line), "--head", str(head), "--mapping", "arkit",
                "-o", str(tmp_path / "shot.usda")]) == 0
    warnings = [w for w in capsys.readouterr().err.splitlines() if w.startswith("warning:")]
    assert len(warnings) == 1
    text = warnings[0]
    assert "no head motion is written" in text and "(joint1)" in text
    assert "root/neck or root/neck/head" in text and "mixamorig:Head" in text  # the mapping's
    assert "--no-motion" in text


def test_when_the_skeleton_has_the_joints_then_generate_gives_no_warning(repo_root, tmp_path,
                                                                         capsys):
    line = repo_root / "sample_stages/shots/affluence/input.json"
    assert cli(["generate", str(line), "-o", str(tmp_path / "shot.usda")]) == 0
    assert "warning:" not in capsys.readouterr().err


def test_when_motion_is_off_then_no_joint_warning_is_given(shared_data, repo_root, tmp_path,
                                                            capsys):
    head = ict_path(shared_data, SINGLE)
    line = repo_root / "sample_stages/shots/affluence/input.json"
    assert cli(["generate", str(line), "--head", str(head), "--mapping", "arkit", "--no-motion",
                "-o", str(tmp_path / "shot.usda")]) == 0
    assert "warning:" not in capsys.readouterr().err
