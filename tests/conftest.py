"""Session-wide checks of the test suite."""

import pytest

from helpers.shared_data import missing_in_ci


def pytest_sessionstart(session):
    """Under CI=true a missing ../shared/data fails the run at once (docs: tests/helpers/shared_data.py)."""
    message = missing_in_ci()
    if message:
        pytest.exit(message, returncode=pytest.ExitCode.TESTS_FAILED)
