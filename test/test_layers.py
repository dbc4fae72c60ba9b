"""The packages' imports are the architecture (docs/architecture.md): the validator loads
nothing of the planner, the planner's core loads no ROS, and the module graph has no cycle,
no function-level import of ours and no file or function over its size limit."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from ros_harness import ROOT

LOADED = ("import json, sys; import {module}; "
          "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {roots})))")


def loaded_by(module: str, *roots: str) -> list[str]:
    """The modules under ``roots`` that importing ``module`` loads, in a fresh interpreter."""
    code = LOADED.format(module=module, roots=set(roots))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.parametrize("module", ["locoman_validator.node", "locoman_validator.simulate"])
def test_the_validator_loads_nothing_of_the_planner(module):
    assert loaded_by(module, "locoman_planner") == []
    # What it shares is data and plumbing only: locoman_common, no planner physics.
    assert "locoman_common.errors" in loaded_by(module, "locoman_common")


def test_the_planners_core_loads_no_ros():
    core = "locoman_planner.contact.task_planner"
    assert loaded_by(core, "rclpy", "locoman_msgs") == []
    assert loaded_by(core, "locoman_validator") == []


def test_the_module_graph_keeps_its_rules():
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "check_structure.py")],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
