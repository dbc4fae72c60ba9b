"""Test-session settings and fixtures shared by every test directory.

ROS 2 isolation: every node a test starts, and every client in this process, uses a domain
id of this session's own (of this worker's own, under pytest-xdist) and discovers peers on
this machine only. Set here, before any test module imports rclpy.

Plans that several directories' tests read are planned once per run here (session scope):
the tests only read them.
"""

import os
from pathlib import Path

import pytest


def _domain_id() -> int:
    """20..99, from this run's process; pytest-xdist's workers (children of the run's
    process, numbered gw0, gw1, ...) take consecutive ids, so no two share one."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker is None:
        return 20 + os.getpid() % 80
    count = int(os.environ["PYTEST_XDIST_WORKER_COUNT"])
    return 20 + (os.getppid() * count + int(worker.removeprefix("gw"))) % 80


os.environ["ROS_DOMAIN_ID"] = str(_domain_id())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)

ROOT = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def demonstrator():
    """The MOSAR demonstrator scene (the WM's)."""
    from locoman_planner.model.scene import load_scene

    return load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")


def _plan(scene, goal):
    from locoman_planner.contact.progress import Progress
    from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner

    result = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(120))
    assert result.ok, result.message
    return result.value


@pytest.fixture(scope="session")
def d3_result(demonstrator):
    """The paper's D3 as config/tasks/D3.yaml asks it (one walking step, then module_4 from
    servicer/s5 onto client/c1), with its locomotion graph (recording it changes no plan)."""
    from locoman_common.state import ContactState
    from locoman_planner.contact.task_planner import TaskGoal

    return _plan(demonstrator, TaskGoal(3, ContactState.initial(demonstrator),
                                        object_id="module_4", place_support="client/c1",
                                        place_rotation_index=1, seed=1, include_graph=True))


@pytest.fixture(scope="session")
def walk(demonstrator):
    """One walking step of the WM: ee_b from its start onto servicer/s3 (ee_a stays on s1)."""
    from locoman_common.state import ContactState
    from locoman_planner.contact.task_planner import TaskGoal

    return _plan(demonstrator, TaskGoal(1, ContactState.initial(demonstrator),
                                        target_support="servicer/s3", seed=1)).plan
