"""Shared set-up for the Python tests: the client modules on ``sys.path``, the dujd binary and how
a test stops the processes it started.

Environment:
    DUJD_BIN            the dujd binary (default: target/debug/dujd, built with
                        ``cargo build -p dujd`` if missing)
    DUJD_LAYOUT_JSON    a file holding the layout JSON (instead of running the example)
    DUJD_LAYOUT_BIN     a prebuilt ``layout`` example binary (target/debug/examples/layout)
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CLIENT_DIR = REPO / "client-example" / "python"
sys.path.insert(0, str(CLIENT_DIR))


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def dujd_bin() -> Path:
    """The dujd binary; built once if it is missing."""
    env = os.environ.get("DUJD_BIN")
    if env:
        path = Path(env)
        if not path.is_file():
            pytest.fail(f"DUJD_BIN={env} is not a file")
        return path
    path = REPO / "target" / "debug" / "dujd"
    if not path.is_file():
        subprocess.run(["cargo", "build", "-q", "-p", "dujd"], cwd=REPO, check=True)
    return path


def stop_process(proc: subprocess.Popen, timeout: float) -> int:
    """Stops ``proc`` as a user would: SIGTERM (a daemon or bridge then writes its last words),
    SIGKILL if it has not ended ``timeout`` s later; returns its exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
