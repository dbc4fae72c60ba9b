"""`locoman export PLAN --mcap OUT.mcap` as an operator runs it: a plan file written as the
CLI writes one becomes a bag that the mcap reader and the ROS 2 decoder read back; bad
input ends with its exit code and one line, and leaves no file."""

from __future__ import annotations

import subprocess

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_harness import ROOT

from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene
from locoman_planner.model.state import ContactState
from locoman_planner.ros.cli import BAD_INPUT, PLANNED

LOCOMAN = str(ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "locoman")


def locoman(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([LOCOMAN, *args], capture_output=True, text=True, timeout=180,
                          cwd=ROOT)


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """MIRROR's L6 (one walking step), planned offline and written as `locoman plan
    --output` writes it."""
    from locoman_planner.ros.cli import write_plan
    from locoman_planner.ros.conversions import plan_msg
    from locoman_planner.ros.fields import to_data

    scene = load_scene(ROOT / "config" / "scenes" / "mirror_telescope.yaml")
    goal = TaskGoal(1, ContactState.initial(scene), target_support="backplane/pp1m1", seed=1)
    result = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok, result.message
    data = to_data(plan_msg(scene, result.value.plan))
    path = tmp_path_factory.mktemp("plan") / "L6_plan.yaml"
    write_plan(data, str(path))
    return path, data


def test_export_writes_a_bag_that_reads_back(plan_file, tmp_path):
    path, data = plan_file
    out = tmp_path / "L6.mcap"
    run = locoman("export", str(path), "--mcap", str(out))
    assert run.returncode == PLANNED, run.stderr
    assert str(out) in run.stdout and "Traceback" not in run.stderr
    with open(out, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        states = [(m, d) for _, c, m, d in reader.iter_decoded_messages()
                  if c.topic == "/joint_states"]
    counts = {c.topic: summary.statistics.channel_message_counts[i]
              for i, c in summary.channels.items()}
    points = data["trajectory"]["points"]
    assert counts["/joint_states"] == counts["/tf"] == len(points)
    assert counts["/locoman/latch_events"] == len(data["latch_commands"])
    assert counts["/tf_static"] == counts["/robot_description"] == 1
    names = data["trajectory"]["joint_names"]
    for (message, state), point in zip(states, points):
        order = [list(state.name).index(n) for n in names]
        assert [state.position[i] for i in order] == point["positions"]
    assert states[-1][0].log_time == points[-1]["time_from_start"]["sec"] * 10 ** 9 \
        + points[-1]["time_from_start"]["nanosec"]


@pytest.mark.parametrize("target", ["no_such_dir/plan.mcap", "plan.bag"])
def test_export_to_a_bad_path_says_so_and_writes_nothing(plan_file, tmp_path, target):
    path, _ = plan_file
    run = locoman("export", str(path), "--mcap", str(tmp_path / target))
    assert run.returncode == BAD_INPUT
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "--mcap" in lines[0], run.stderr
    assert list(tmp_path.iterdir()) == []


def test_export_of_a_file_that_is_no_plan_says_so(tmp_path):
    bad = tmp_path / "not_a_plan.yaml"
    bad.write_text("robot: mosar_wm\n")
    run = locoman("export", str(bad), "--mcap", str(tmp_path / "out.mcap"))
    assert run.returncode == BAD_INPUT
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr
    assert not (tmp_path / "out.mcap").exists()
