"""The shipped MIRROR robot file describes the MAR as modules (torso, arm_l, arm_r) and
their assemblies; its first assembly is the URDF's. Planned with it, a shipped MIRROR task
gives the plan, byte for byte, that the same robot file without its modules gives (its one
URDF, as it was read before modules existed).

Here L6 and LM6 (a walk, and a loco-manipulation that ends in a manipulation), for the
suite's time: the 17 take 455 s on this machine. src/locoman_planner/test/test_modules.py
shows the models equal number for number at every root, and ``bench/same_plans.py``
compares all 22 shipped tasks with the plans of the code before modules (docs/modules.md)."""

from __future__ import annotations

import dataclasses
import math

import pytest
import yaml
from mar_plans import TASKS, plan_task, scene_of

from locoman_common.scene import read_scene
from locoman_planner.contact.task_planner import TaskOptions
from locoman_planner.model.robot import Robot
from locoman_planner.model.scene import load_scene
from locoman_planner.ros.conversions import plan_msg
from locoman_planner.ros.fields import to_data

MIRROR_TASKS = sorted(p.stem for p in TASKS.glob("*.yaml")
                      if scene_of(p.stem).name.startswith("mirror") and p.stem[0] not in "AR")
# The first plan found, as in test_controller_conformance: identity does not need the
# search for a cheaper plan, which would repeat the same computations for longer.
OPTIONS = TaskOptions(optimality_gap=math.inf)


def _one_urdf(config):
    return Robot(dataclasses.replace(config, modular=None, assembly=None))


def _plan_text(scene, name: str) -> str:
    _, result = plan_task(scene, name, OPTIONS)
    plans = [to_data(plan_msg(scene, plan)) for plan in [result.plan, *result.alternatives]]
    return yaml.safe_dump(plans)


@pytest.fixture(scope="module")
def scenes():
    return {}


def test_the_shipped_tasks_include_every_mirror_family():
    assert len(MIRROR_TASKS) == 17
    assert {"L6", "M6", "LM6", "DA1", "PRP1"} <= set(MIRROR_TASKS)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["L6", "LM6"])
def test_the_modular_mirror_plans_each_shipped_task_byte_for_byte_as_its_urdf(name, scenes):
    path = scene_of(name)
    if path not in scenes:
        scenes[path] = (load_scene(path), read_scene(path, _one_urdf))
    modular, monolithic = scenes[path]
    assert modular.robot.config.modular is not None and modular.robot.assembly == "mar"
    assert monolithic.robot.config.modular is None
    assert _plan_text(modular, name) == _plan_text(monolithic, name)
