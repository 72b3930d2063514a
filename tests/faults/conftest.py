"""Fault injection: signals, concurrent runs, full disks, bad input, leftovers.

Each test provokes the fault in a child process or through the API and checks what a
careful user expects: nothing computed is lost, the message names the thing, the process
never crashes, no temporary folder is left behind.
"""
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def mr_cosim(*args, tmpdir=None, preexec=None, **kw):
    """``mr-cosim ARGS`` as a child process with SIGINT at its default disposition (a
    background job of a non-interactive shell ignores it otherwise) and its own TMPDIR."""
    env = dict(os.environ)
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)

    def setup():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if preexec is not None:
            preexec()
    return subprocess.Popen([sys.executable, "-m", "cosim.cli", *map(str, args)],
                            cwd=kw.pop("cwd", ROOT), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=setup, **kw)


@pytest.fixture
def own_tmp(tmp_path):
    """A TMPDIR of the test's own, to see what the child leaves behind."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    return folder
