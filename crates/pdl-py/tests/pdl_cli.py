"""The `pdl` binary the test command built (PDL_CLI), for the tests that compare Python with
the CLI; a test skips if none is given."""

import json
import os
import subprocess
from typing import Any


def run(*args: str) -> "subprocess.CompletedProcess[str]":
    """Run `pdl ARGS`, capturing its text output (any exit status)."""
    import pytest

    exe = os.environ.get("PDL_CLI")
    if not exe:
        pytest.skip("PDL_CLI not set (scripts/test-all sets it)")
    return subprocess.run([exe, *args], capture_output=True, text=True)


def json_out(*args: str) -> Any:
    """Run `pdl ARGS`, which must succeed, and parse its stdout as JSON."""
    out = run(*args)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)
