"""Shared synthetic geometry for the frame tests (no tests/__init__.py needed)."""

import numpy as np
import pytest

from frame.rotation import rotation_matrix


@pytest.fixture
def rng():
    return np.random.default_rng(20240613)


@pytest.fixture
def four_images():
    """Four near-vertical images of a 2 x 2 block, f = 100 mm, flying height about 1000 m.

    Returns (positions (4, 3), rotations (4, 3, 3), focal_length_mm).  Two strips flown in
    opposite directions (kappa about 0 and 180 deg), 60 % forward and side overlap over the
    ground square [0, 600] x [0, 600].
    """
    positions = np.array([[100.0, 150.0, 1000.0], [500.0, 160.0, 1010.0],
                          [110.0, 450.0, 995.0], [505.0, 440.0, 1005.0]])
    opk = np.radians([[1.0, -2.0, 0.5], [-1.5, 1.0, -1.0], [2.0, 1.5, 179.0], [-0.5, -1.0, -178.5]])
    return positions, rotation_matrix(opk[:, 0], opk[:, 1], opk[:, 2]), 100.0


@pytest.fixture
def fresh_native(tmp_path, monkeypatch):
    """frame.native as in a new process: an empty kernel cache in ``tmp_path``, nothing loaded,
    no fallback note printed yet, code generation enabled; the registry is reset again afterwards."""
    from frame.native import registry

    cache = tmp_path / "kernel-cache"
    monkeypatch.setenv("PUSHBROOM_CACHE_DIR", str(cache))
    monkeypatch.delenv("PUSHBROOM_NO_CODEGEN", raising=False)
    registry.reset()
    yield cache
    registry.reset()
