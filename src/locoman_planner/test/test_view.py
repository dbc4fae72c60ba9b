"""The scene summary and the picture of a robot standing in its scene."""

import subprocess
import sys

from project_paths import MAR_SCENE, WM_SCENE

from locoman_planner.view import RobotPose, describe_scene, render_png


def test_summary_lists_supports_objects_and_latches(wm_scene):
    text = describe_scene(wm_scene)
    for support in wm_scene.supports:
        assert support in text
    assert "module_1/bottom latched to servicer/s2 (r = 1)" in text
    assert "servicer/s1" in text and ": ee_a" in text
    assert "14.00 kg" in text


def test_render_writes_a_png(tmp_path, mar_scene):
    path = render_png(mar_scene, RobotPose.initial(mar_scene), tmp_path / "mar.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def _locoman(*args):
    return subprocess.run([sys.executable, "-m", "locoman_planner.ros.cli", *args],
                          capture_output=True, text=True, timeout=120)


def test_cli_scene_prints_and_draws(tmp_path):
    done = _locoman("scene", str(WM_SCENE), "--png", str(tmp_path / "wm.png"),
                    "--joint", "wm_j4=0.3")
    assert done.returncode == 0, done.stderr
    assert "supports (15)" in done.stdout and (tmp_path / "wm.png").stat().st_size > 20_000


def test_cli_scene_explains_bad_input():
    done = _locoman("scene", str(MAR_SCENE), "--png", "/tmp/x.png", "--joint", "wm_j1=0")
    assert done.returncode == 2 and "mirror_mar has no joint 'wm_j1'" in done.stderr
    done = _locoman("scene", "/nonexistent/scene.yaml")
    assert done.returncode == 2 and "cannot read" in done.stderr
    assert "Traceback" not in done.stderr


def test_cli_scene_draws_a_colliding_start_and_says_the_nodes_refuse_it(tmp_path):
    import yaml
    from project_paths import ROOT

    data = yaml.safe_load(WM_SCENE.read_text())
    data["robot"] = str(ROOT / "config" / "robots" / "mosar_wm.yaml")
    # wm_j3 at 90 deg lays the arm flat 0.25 m above the bench, into the 0.35 m modules.
    data["initial_state"]["joint_positions"].update(wm_j3=1.57, wm_j4=0.0, wm_j5=0.0)
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(data))
    done = _locoman("scene", str(scene), "--png", str(tmp_path / "x.png"))
    assert done.returncode == 2, done.stderr
    assert "the start is in collision" in done.stderr and "refuse" in done.stderr
    assert (tmp_path / "x.png").stat().st_size > 20_000 and "Traceback" not in done.stderr
