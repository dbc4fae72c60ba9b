"""The executor's follow_joint_trajectory backend against the stand-ins of a robot's stack
(ros/mock_robot.py): a trajectory controller with joint_trajectory_controller's acceptance
rules and error codes, and an SI driver. D3 runs through them to its end; then a cancel
mid-motion, a controller abort, a refused segment, a failed latch and missing servers, each
ending the goal with its code while the world state stays what the robot reported.

One executor (robot_interface follow_joint_trajectory, max_time_scale 10) serves every
test; each test starts the stand-ins it needs and resets the world to the scene's start."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
from ros_harness import ROOT, stop_process, wait_for

from locoman_common.errors import ErrorCode
from locoman_common.ros.durations import seconds
from locoman_common.state import ContactState
from locoman_planner.model.scene import load_scene
from locoman_planner.ros.client import LocomanClient
from locoman_planner.ros.conversions import plan_msg

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner"
NS = "/fjt_test"
ACTION, SERVICE = f"{NS}/arm_controller/follow_joint_trajectory", f"{NS}/si/command_latch"
SCALE = 10.0  # plan s per wall s: the stand-in follows the scaled trajectory


@contextlib.contextmanager
def started(executable: str, *ros_args: str, ready: str = "ready"):
    """A node of ours in a process of its own, once it logged ``ready``; always stopped."""
    process = subprocess.Popen([str(BIN / executable), "--ros-args", *ros_args],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    process.lines = []  # its output, read all along so that the pipe never fills
    reader = threading.Thread(target=lambda: process.lines.extend(process.stdout), daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: any(ready in line for line in process.lines)
                        or process.poll() is not None, 60), executable
        assert process.poll() is None, "".join(process.lines)
        yield process
    finally:
        stop_process(process)


SCENE = load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")
START = ContactState.initial(SCENE).q  # where the scene file has the robot, rad


def controller(*params: str, off: float = 0.0):
    """The stand-in controller, its robot at the scene's start (``off`` rad from it)."""
    joints = ",".join(SCENE.robot.joint_names)
    start = ",".join(repr(float(x) + off) for x in START)
    return started("mock_controller", "-p", f"joints:=[{joints}]", "-p", f"action_name:={ACTION}",
                   "-p", f"initial_positions:=[{start}]",
                   *[arg for p in params for arg in ("-p", p)])


def si_driver(*params: str):
    return started("mock_si_driver", "-p", f"service_name:={SERVICE}",
                   *[arg for p in params for arg in ("-p", p)])


@pytest.fixture(scope="module")
def started_executor(ros_node):
    """The executor, and the world it starts in (the scene file's)."""
    with started("executor", "-r", f"__ns:={NS}", "--params-file",
                 str(ROOT / "config" / "executor.yaml"), "--params-file",
                 str(ROOT / "config" / "executor_ros2_control.yaml"),
                 "-p", f"controller_action:={ACTION}", "-p", f"si_driver_service:={SERVICE}",
                 "-p", "max_time_scale:=10.0", "-p", "controller_timeout:=3.0"):
        client = LocomanClient(ros_node, NS, timeout=30.0)
        yield client, client.world_state()


@pytest.fixture
def client(started_executor):
    return started_executor[0]


@pytest.fixture
def world(started_executor):
    """The scene file's world, set again before the test."""
    client, initial = started_executor
    return client.set_world_state(initial)


def test_d3_runs_through_the_controller_and_the_si_driver(client, world, d3_result,
                                                            demonstrator):
    plan = plan_msg(demonstrator, d3_result.plan)
    with controller("position_offset:=0.002"), si_driver() as driver:
        done = client.execute_plan(plan, time_scale=SCALE).result(120)
    assert done.error_code == ErrorCode.SUCCESS and done.completed, done.error_message
    robot = done.world.robot
    assert (robot.grounded_end_effector, robot.base_support) == ("ee_b", "servicer/s3")
    # Every pair is as the plan's last command for it left it; the driver got them in order.
    held = {frozenset((latch.interface_a, latch.interface_b)) for latch in done.world.latches}
    last = {frozenset((c.interface_a, c.interface_b)): c.latch for c in plan.latch_commands}
    assert all((pair in held) == latched for pair, latched in last.items())
    told = [line.split("]: ", 1)[1].split(":")[0] for line in driver.lines if "latch " in line]
    assert told == [f"{'latch' if c.latch else 'unlatch'} "
                    f"{'|'.join(sorted((c.interface_a, c.interface_b)))}"
                    for c in plan.latch_commands]
    # The joints are what the controller reported (its actual = desired + 0.002 rad), not
    # the plan's end.
    end = np.array(plan.trajectory.points[-1].positions)
    assert np.allclose(np.array(robot.joint_state.position) - end, 0.002, atol=1e-6)


def test_a_cancel_mid_motion_is_passed_on_and_the_world_is_where_the_robot_holds(
        client, world, walk, demonstrator):
    plan = plan_msg(demonstrator, walk)
    with controller(), si_driver():
        # At 2 (not SCALE): the rest of the walk lasts seconds, a cancel comes well before.
        executing = client.execute_plan(plan, time_scale=2.0)
        assert wait_for(lambda: (executing.feedback() or 0) and
                        executing.feedback().plan_time > 2.0, 60, 0.01)
        result = executing.cancel(30)
    assert result.error_code == ErrorCode.CANCELED and not result.completed, result.error_message
    duration = seconds(plan.trajectory.points[-1].time_from_start)
    assert 2.0 < result.plan_time < duration
    moved = np.array(result.world.robot.joint_state.position)
    assert not np.allclose(moved, plan.trajectory.points[-1].positions, atol=1e-3)
    assert not np.allclose(moved, plan.trajectory.points[0].positions, atol=1e-3)
    assert result.world.revision == world.revision + 1


def test_a_controller_abort_ends_the_goal_with_its_code_and_words(client, world, walk,
                                                                  demonstrator):
    plan = plan_msg(demonstrator, walk)
    with controller("disturb_after:=0.3", "disturbance:=0.2"), si_driver():
        result = client.execute_plan(plan, time_scale=SCALE).result(60)
    assert result.error_code == ErrorCode.CONTROLLER_FAILED and not result.completed
    assert "PATH_TOLERANCE_VIOLATED" in result.error_message and "rad off" in result.error_message
    # The world has the positions the controller reported last: 0.2 rad off its reference.
    reported = np.array(result.world.robot.joint_state.position)
    first = np.array(plan.trajectory.points[0].positions)
    assert np.max(np.abs(reported - first)) > 0.15


def test_a_goal_tolerance_missed_at_a_segments_end_aborts(client, world, walk, demonstrator):
    """0.02 rad off all along: inside the path tolerance (0.05 rad), outside the goal
    tolerance (0.01 rad) once the first segment ends and goal_time_tolerance (1 s) passes."""
    plan = plan_msg(demonstrator, walk)
    with controller("position_offset:=0.02"), si_driver():
        result = client.execute_plan(plan, time_scale=SCALE).result(60)
    assert result.error_code == ErrorCode.CONTROLLER_FAILED
    assert "GOAL_TOLERANCE_VIOLATED" in result.error_message, result.error_message


def test_the_cli_executes_a_plan_file_and_ctrl_c_stops_it(started_executor, world, walk,
                                                         demonstrator, tmp_path):
    from locoman_planner.ros.fields import to_data
    from locoman_planner.ros.output_files import write_plan

    path = tmp_path / "walk.yaml"
    write_plan(to_data(plan_msg(demonstrator, walk)), str(path))
    locoman = [str(BIN / "locoman"), "execute", str(path), "--namespace", NS, "--timeout", "30"]
    with controller(), si_driver():
        done = subprocess.run([*locoman, "--time-scale", "10"], capture_output=True,
                              text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.startswith("SUCCESS: executed"), done.stdout
    started_executor[0].set_world_state(started_executor[1])
    with controller(), si_driver():  # the robot back at the start
        running = subprocess.Popen([*locoman, "--time-scale", "1"], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, cwd=ROOT)
        progress: list[str] = []  # its stderr: a progress line once the robot moves
        reader = threading.Thread(target=lambda: progress.extend(running.stderr), daemon=True)
        reader.start()
        assert wait_for(lambda: any(line.startswith("executing") for line in progress), 60)
        time.sleep(1.0)  # into the motion (10.8 s of it)
        running.send_signal(signal.SIGINT)
        running.wait(60)
        reader.join(10)
        out, err = running.stdout.read(), "".join(progress)
    assert running.returncode == 130, out + err
    assert "stopping the robot along its path" in err and "Traceback" not in err
    assert out.startswith("CANCELED: ") and "stopped at" in out, out


def test_a_controller_that_never_ends_a_segment_is_canceled_in_time(client, world, walk,
                                                                   demonstrator):
    plan = plan_msg(demonstrator, walk)
    with controller("hang:=true"), si_driver():
        result = client.execute_plan(plan, time_scale=SCALE).result(60)
    assert result.error_code == ErrorCode.CONTROLLER_FAILED and not result.completed
    assert "did not end motion segment" in result.error_message, result.error_message


def test_a_controller_that_rejects_a_segment_moves_nothing(client, world, walk, demonstrator):
    plan = plan_msg(demonstrator, walk)
    # A controller that is not active refuses every goal.
    with controller("active:=false"), si_driver():
        result = client.execute_plan(plan, time_scale=SCALE).result(60)
    assert result.error_code == ErrorCode.CONTROLLER_FAILED and "rejected" in result.error_message
    assert result.world.revision == world.revision and result.plan_time == 0.0


def test_a_robot_away_from_the_plans_start_is_refused_before_anything_is_sent(
        client, world, walk, demonstrator):
    plan = plan_msg(demonstrator, walk)
    with controller(off=0.05), si_driver() as driver:
        result = client.execute_plan(plan, time_scale=SCALE).result(60)
    assert result.error_code == ErrorCode.INVALID_GOAL, result.error_message
    assert "0.0500 rad from the plan's start" in result.error_message
    assert result.world.revision == world.revision
    assert not any("latch " in line for line in driver.lines)


def test_a_failed_latch_ends_the_goal_and_the_pair_stays_unlatched(client, world, walk,
                                                                    demonstrator):
    plan = plan_msg(demonstrator, walk)
    command = next(c for c in plan.latch_commands if c.latch)
    with controller(), si_driver(f"fail_pairs:=['{command.interface_a}|{command.interface_b}']"):
        result = client.execute_plan(plan, time_scale=SCALE).result(60)
    assert result.error_code == ErrorCode.LATCH_FAILED, result.error_message
    assert "MECHANISM_FAILED" in result.error_message and command.interface_a in result.error_message
    pairs = {(latch.interface_a, latch.interface_b) for latch in result.world.latches}
    assert (command.interface_a, command.interface_b) not in pairs
    assert result.plan_time == pytest.approx(seconds(command.time_from_start), abs=1e-6)


@pytest.mark.parametrize("missing", ["controller", "si_driver"])
def test_a_missing_server_is_found_before_anything_moves(client, world, walk, demonstrator,
                                                          missing):
    plan = plan_msg(demonstrator, walk)
    present = si_driver() if missing == "controller" else controller()
    with present:
        result = client.execute_plan(plan, time_scale=SCALE).result(60)
    assert result.error_code == ErrorCode.NOT_AVAILABLE
    assert ("No trajectory controller" if missing == "controller" else "No SI driver") \
        in result.error_message and "Nothing moved" in result.error_message
    assert result.world.revision == world.revision
