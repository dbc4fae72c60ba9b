"""The core's failure values."""

import pytest

from locoman_common.errors import ErrorCode, Outcome


def test_success_carries_its_value():
    outcome = Outcome.success([1, 2])
    assert outcome.ok and outcome.value == [1, 2] and outcome.message == ""


def test_failure_carries_code_and_sentence_and_no_value():
    outcome = Outcome.failure(ErrorCode.NO_PATH, "No collision-free path within 5 s.")
    assert not outcome.ok
    assert outcome.code == ErrorCode.NO_PATH and outcome.value is None


@pytest.mark.parametrize("code, message", [(ErrorCode.SUCCESS, "fine"), (ErrorCode.NO_PATH, "")])
def test_a_failure_must_be_a_real_failure_with_a_message(code, message):
    with pytest.raises(ValueError):
        Outcome.failure(code, message)

