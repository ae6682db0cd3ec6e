"""The real data of ``../shared/data`` beside the checkout, for the tests that need it.

A user's clone has no such folder: those tests are skipped with the reason.  In CI
(``CI=true``) a green run must mean that they ran, so there a missing folder or file fails the
test (and ``tests/conftest.py`` fails the whole run at its start when the folder is absent).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

#: ``../shared/data`` beside the checkout (this file is ``tests/helpers/shared_data.py``).
SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def in_ci() -> bool:
    """True under continuous integration: the environment variable CI is ``true`` (or 1, yes)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


def missing_in_ci() -> str | None:
    """The message that fails a CI run without the data folder; None when all is well."""
    if in_ci() and not SHARED_DATA.is_dir():
        return (f"CI=true but the real-data folder {SHARED_DATA} (../shared/data beside the checkout) is missing: "
                "the tests that need it would be skipped, so the run fails")
    return None


def shared_data(*parts: str) -> Path:
    """The path of ``../shared/data/<parts>``; skips the calling test when it is absent (fails under CI).

    Call it in a test or a fixture.
    """
    path = SHARED_DATA.joinpath(*parts)
    if path.exists():
        return path
    message = f"real data not found: {path} (the ../shared/data folder beside the checkout)"
    if in_ci():
        pytest.fail(f"{message}; CI=true requires it", pytrace=False)
    pytest.skip(message)


def optional_shared_data(*parts: str) -> Path | None:
    """Like :func:`shared_data` for tests that also run without the file: None when it is absent
    (outside CI; under CI absence fails)."""
    path = SHARED_DATA.joinpath(*parts)
    if path.exists():
        return path
    if in_ci():
        pytest.fail(f"real data not found: {path}; CI=true requires it", pytrace=False)
    return None
