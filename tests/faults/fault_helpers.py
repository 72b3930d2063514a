"""What the fault tests share: the ``mr-cosim`` child process and the waits on it.

A module of its own name (not ``conftest``: tests/integration/conftest.py holds that name in
a run that collects both folders), imported by the tests as ``fault_helpers``.
"""
import os
import signal
import subprocess
import sys
from pathlib import Path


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
                            cwd=kw.pop("cwd", ROOT), env=env,
                            stdout=kw.pop("stdout", subprocess.PIPE), stderr=subprocess.PIPE,
                            text=True, preexec_fn=setup, **kw)


def handles_sigterm(pid) -> bool:
    """Whether process ``pid`` has a handler of its own for SIGTERM (Linux: the SigCgt mask
    of /proc/PID/status). ``cosim.cli.main`` installs it in its first line, with SIGINT's: until
    then, Python's own start runs with the default dispositions."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


def wait_for_handler(child, hang=300.0):
    """Wait until ``child`` (a `mr_cosim` process) handles signals itself: the event, not a
    time (``hang`` only ends a test whose child hangs)."""
    import time
    end = time.monotonic() + hang
    while not handles_sigterm(child.pid):
        assert child.poll() is None, f"it ended before its handler was installed: " \
                                     f"{child.returncode}, {child.stderr.read()}"
        assert time.monotonic() < end, f"no handler after {hang} s"
        time.sleep(0.001)


class HeldStdout:
    """A pipe for a child's stdout that is full before the child starts: the child's first
    write to stdout (a command's result, printed when its work is done) waits until the
    test reads (`release`). So the child cannot end before the test has sent its signal,
    however slow or fast the machine: it waits for the signal, not for the clock."""

    def __init__(self):
        import fcntl
        self.read_fd, self.write_fd = os.pipe()
        fcntl.fcntl(self.write_fd, 1031, 4096)  # F_SETPIPE_SZ: the smallest pipe, one page
        flags = fcntl.fcntl(self.write_fd, fcntl.F_GETFL)
        fcntl.fcntl(self.write_fd, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self.filler = 0
        try:
            while True:
                self.filler += os.write(self.write_fd, b"#" * 4096)
        except BlockingIOError:
            pass
        fcntl.fcntl(self.write_fd, fcntl.F_SETFL, flags)  # the child writes blocking

    def started(self):
        """The child has its copy: close ours (the reader then sees the end of file)."""
        os.close(self.write_fd)

    def release(self) -> None:
        """Start reading everything (in a thread, beside ``communicate``)."""
        import threading
        self._chunks = []

        def drain():
            with os.fdopen(self.read_fd, "rb") as f:
                self._chunks.append(f.read())
        self._thread = threading.Thread(target=drain, daemon=True)
        self._thread.start()

    def text(self) -> str:
        """What the child wrote to its stdout (after `release` and the child's end)."""
        self._thread.join()
        return self._chunks[0][self.filler:].decode(errors="replace")
