"""Fixtures of the RPC tests: the real RPC files of ../shared/data/rpc (tests/helpers/shared_data.py)."""

import pytest

from helpers.shared_data import shared_data


@pytest.fixture
def rpc_data():
    """The folder ../shared/data/rpc beside the checkout."""
    return shared_data("rpc").resolve()
