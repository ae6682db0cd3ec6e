"""The real-data helper (issue 11, item 16): skipped with its reason in a user's clone, a failed run
under CI=true, so that a green CI always means the real-data checks ran."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import helpers.shared_data as shared

TESTS = Path(__file__).resolve().parent


def test_present_data_is_returned():
    if not shared.SHARED_DATA.is_dir():
        pytest.skip("this checkout has no ../shared/data")
    assert shared.shared_data() == shared.SHARED_DATA


def test_absent_data_skips_outside_ci_and_fails_in_ci(tmp_path, monkeypatch):
    monkeypatch.setattr(shared, "SHARED_DATA", tmp_path / "absent")
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match=r"real data not found: .*absent.*beside the checkout"):
        shared.shared_data("rpc", "x.txt")
    assert shared.optional_shared_data("x") is None and shared.missing_in_ci() is None
    for value in ("true", "TRUE", "1"):
        monkeypatch.setenv("CI", value)
        with pytest.raises(pytest.fail.Exception, match="CI=true requires it"):
            shared.shared_data("rpc", "x.txt")
        with pytest.raises(pytest.fail.Exception):
            shared.optional_shared_data("x")
        assert "the run fails" in shared.missing_in_ci()
    monkeypatch.setenv("CI", "false")
    assert not shared.in_ci()


def _clone_without_data(tmp_path):
    """A checkout holding this suite's conftest.py and helper and one test that needs real data."""
    clone = tmp_path / "clone"
    (clone / "tests" / "helpers").mkdir(parents=True)
    shutil.copy(TESTS / "conftest.py", clone / "tests" / "conftest.py")
    shutil.copy(TESTS / "helpers" / "shared_data.py", clone / "tests" / "helpers" / "shared_data.py")
    (clone / "tests" / "test_real.py").write_text(
        "from helpers.shared_data import shared_data\n\n\ndef test_needs_it():\n    shared_data('bal')\n")
    (clone / "pyproject.toml").write_text('[tool.pytest.ini_options]\ntestpaths = ["tests"]\n'
                                          'addopts = "-ra --import-mode=importlib -p no:cacheprovider"\n'
                                          'pythonpath = ["tests"]\n')
    assert not (tmp_path / "shared" / "data").exists()
    return clone


@pytest.mark.parametrize("ci", [None, "true"])
def test_a_clone_without_the_data_folder(tmp_path, ci):
    clone = _clone_without_data(tmp_path)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        env["CI"] = ci
    run = subprocess.run([sys.executable, "-m", "pytest", "-q"], cwd=clone, env=env, capture_output=True, text=True,
                         timeout=120)
    output = run.stdout + run.stderr
    if ci:
        assert run.returncode == pytest.ExitCode.TESTS_FAILED, output
        assert "CI=true but the real-data folder" in output and "is missing" in output
    else:
        assert run.returncode == 0, output
        assert "1 skipped" in output and "real data not found" in output
