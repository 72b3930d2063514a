"""Fault injection: signals, concurrent runs, full disks, bad input, leftovers.

Each test provokes the fault in a child process or through the API and checks what a
careful user expects: nothing computed is lost, the message names the thing, the process
never crashes, no temporary folder is left behind.
"""
import pytest


@pytest.fixture
def own_tmp(tmp_path):
    """A TMPDIR of the test's own, to see what the child leaves behind."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    return folder
