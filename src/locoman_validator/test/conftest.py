"""Fixtures of the validator's own tests: the demonstrator scene and a validator for it."""

import pytest
from validator_hand_plans import WM_SCENE

from locoman_planner.model.scene import load_scene
from locoman_validator.simulate import ValidationOptions, Validator


@pytest.fixture(scope="session")
def scene():
    return load_scene(WM_SCENE)


@pytest.fixture(scope="session")
def validator(scene):
    return Validator(scene, ValidationOptions())
