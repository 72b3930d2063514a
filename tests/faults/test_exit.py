"""A process that ran Python FMUs ends cleanly: no abort at exit.

pythonfmu 0.7.0 writes into freed memory when the process exits (its library destructor
resets a static shared_ptr that glibc's atexit handlers destroyed just before; see
cosim.fmi), and glibc aborts ("corrupted double-linked list") when that write hits a
free chunk's list pointer. cosim.fmi releases the pointer when the library's last
instance is freed. With glibc's per-thread cache off (``glibc.malloc.tcache_count=0``)
freed chunks go straight to the lists, where the write breaks them: without the
workaround 15 of 92 interrupted runs aborted so (10 of these 40), with it none of 80.
"""
import collections
import random
import signal
import time

import pytest

from conftest import mr_cosim, wait_for_handler

from cosim import fmi


@pytest.mark.subprocess
@pytest.mark.slow
def test_interrupted_runs_end_without_an_abort(system_ssp, tmp_path, own_tmp, monkeypatch):
    monkeypatch.setenv("GLIBC_TUNABLES", "glibc.malloc.tcache_count=0")  # see the top
    rng = random.Random(2)
    outcome = collections.Counter()
    aborted = []
    for attempt in range(40):
        child = mr_cosim("run", "--system", system_ssp, "--duration", 600, "--out",
                         tmp_path / f"run{attempt}", tmpdir=own_tmp)
        # from its handler on (before it, Python's own start has the default dispositions:
        # a SIGINT there is Python's KeyboardInterrupt, exit 1); before, this test failed
        # once on a loaded machine with {130: 38, 1: 2}: a SIGINT while cosim.lifecycle was
        # imported made the old handler import it half-initialised (ImportError, exit 1)
        wait_for_handler(child)
        time.sleep(rng.uniform(0.0, 2.0))
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=300)
        outcome[child.returncode] += 1
        if child.returncode == -signal.SIGABRT or "corrupted" in err:
            aborted.append((attempt, err[-300:]))
    assert not aborted, (dict(outcome), aborted)
    assert set(outcome) == {130}, dict(outcome)


class _Library:
    """A stand-in for a pythonfmu library (ctypes): counts finalizePythonInterpreter."""

    def __init__(self, hook=True):
        self._handle = id(self)
        self.released = 0
        if hook:
            self.finalizePythonInterpreter = _Hook(self)


class _Hook:
    def __init__(self, library):
        self.library = library

    def __call__(self):
        self.library.released += 1


def test_the_python_state_goes_with_the_librarys_last_instance():
    lib, other = _Library(), _Library()
    for _ in range(4):  # four dampers, one library
        fmi.instantiate_python_fmu(lib, lambda: None)
    fmi.instantiate_python_fmu(other, lambda: None)
    for _ in range(3):
        fmi.free_python_fmu(lib, lambda: None)
    assert lib.released == 0, "released while an instance of the library lived"
    fmi.free_python_fmu(lib, lambda: None)
    assert (lib.released, other.released) == (1, 0)
    fmi.free_python_fmu(other, lambda: None)
    assert other.released == 1
    fmi.instantiate_python_fmu(lib, lambda: None)  # a later run makes a new one
    fmi.free_python_fmu(lib, lambda: None)
    assert lib.released == 2


def test_a_failed_instance_releases_the_state_made_for_it():
    lib = _Library()

    def fail():
        raise RuntimeError("fmi2Instantiate returned NULL")
    with pytest.raises(RuntimeError):
        fmi.instantiate_python_fmu(lib, fail)
    assert lib.released == 1
    fmi.instantiate_python_fmu(lib, lambda: None)
    with pytest.raises(RuntimeError):
        fmi.instantiate_python_fmu(lib, fail)
    assert lib.released == 1, "released while another instance lived"
    fmi.free_python_fmu(lib, lambda: None)
    assert lib.released == 2


def test_a_pythonfmu_without_the_hook_is_freed_as_before():
    lib = _Library(hook=False)
    fmi.instantiate_python_fmu(lib, lambda: None)
    assert fmi.free_python_fmu(lib, lambda: 0) == 0
