"""Every residual kind and kernel size that the library's default workloads use (the demo, BAL,
frame, ADS, RPC and satellite blocks, the comparison of models) is built into the package, so
that they run compiled from the first call, with or without a compiler.  When this fails after an
equation or a kernel changed: ``python -m pushbroom.commands.builtin_workloads`` rewrites the catalogue,
and ``pip install -e .`` rebuilds the library."""

from __future__ import annotations

import pytest

from frame.native import builtin
from pushbroom.commands import builtin_workloads


def test_every_unit_of_the_default_workloads_is_built_in():
    status = builtin.status()
    if status["level"] is None:
        pytest.fail(f"the built-in kernels are not there ({status['reason']}): pip install -e . builds them")
    asked = builtin_workloads.record()
    assert len({unit.stem for unit, _ in asked}) > 50
    assert builtin_workloads.missing_units(asked) == []
