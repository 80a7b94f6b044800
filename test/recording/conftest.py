"""Fixtures shared by the recording tests."""

import pytest
import rclpy
from rclpy.context import Context


@pytest.fixture(scope='module')
def context():
    """A private rclpy context per test module (nodes of one module never see another's)."""
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)
