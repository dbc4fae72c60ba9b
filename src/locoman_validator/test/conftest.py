"""Fixtures of the validator's own tests: the demonstrator scene (the repository's
conftest.py loads it once for every directory) and a validator for it."""

import pytest

from locoman_validator.simulate import ValidationOptions, Validator


@pytest.fixture(scope="session")
def scene(demonstrator):
    return demonstrator


@pytest.fixture(scope="session")
def validator(scene):
    return Validator(scene, ValidationOptions())
