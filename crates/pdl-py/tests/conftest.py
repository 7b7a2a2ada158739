"""Shared fixtures of the Python tests."""

import signal
from typing import Iterator

import pytest


@pytest.fixture
def sigint_raises() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt for the test's duration, whatever the caller set: a test
    suite started with ``nohup … &`` inherits SIGINT ignored, and a test that sends itself
    SIGINT would then wait for work that never stops (issue 14, item 0)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
