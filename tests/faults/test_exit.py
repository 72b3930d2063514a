"""A process that ran Python FMUs ends cleanly: no abort at exit.

The FMUs themselves release pythonfmu's state before its library's destructor runs
(cosim.build.fmi_glue.slave.guard_the_host): valgrind's memcheck finds no access to freed memory
in the library at the exit of fmpy's simulate_fmu, where it found one before (below).
The master's own release (cosim.engine.fmu) stays for pythonfmu FMUs that are not ours.

pythonfmu 0.7.0 writes into freed memory when the process exits (its library destructor
resets a static shared_ptr that glibc's atexit handlers destroyed just before; see
cosim.engine.fmu), and glibc aborts ("corrupted double-linked list") when that write hits a
free chunk's list pointer. cosim.engine.fmu releases the pointer when the library's last
instance is freed. With glibc's per-thread cache off (``glibc.malloc.tcache_count=0``)
freed chunks go straight to the lists, where the write breaks them: without the
workaround 15 of 92 interrupted runs aborted so (10 of these 40), with it none of 80.
"""
import collections
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from fault_helpers import mr_cosim, wait_for_handler

from cosim.engine import fmu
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
        # once on a loaded machine with {130: 38, 1: 2}: a SIGINT while cosim.engine.lifecycle was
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
        fmu.instantiate_python_fmu(lib, lambda: None)
    fmu.instantiate_python_fmu(other, lambda: None)
    for _ in range(3):
        fmu.free_python_fmu(lib, lambda: None)
    assert lib.released == 0, "released while an instance of the library lived"
    fmu.free_python_fmu(lib, lambda: None)
    assert (lib.released, other.released) == (1, 0)
    fmu.free_python_fmu(other, lambda: None)
    assert other.released == 1
    fmu.instantiate_python_fmu(lib, lambda: None)  # a later run makes a new one
    fmu.free_python_fmu(lib, lambda: None)
    assert lib.released == 2


def test_a_failed_instance_releases_the_state_made_for_it():
    lib = _Library()

    def fail():
        raise RuntimeError("fmi2Instantiate returned NULL")
    with pytest.raises(RuntimeError):
        fmu.instantiate_python_fmu(lib, fail)
    assert lib.released == 1
    fmu.instantiate_python_fmu(lib, lambda: None)
    with pytest.raises(RuntimeError):
        fmu.instantiate_python_fmu(lib, fail)
    assert lib.released == 1, "released while another instance lived"
    fmu.free_python_fmu(lib, lambda: None)
    assert lib.released == 2


def test_a_pythonfmu_without_the_hook_is_freed_as_before():
    lib = _Library(hook=False)
    fmu.instantiate_python_fmu(lib, lambda: None)
    assert fmu.free_python_fmu(lib, lambda: 0) == 0


VALGRIND_CHILD = """
import sys
from fmpy import simulate_fmu
for path in sys.argv[1:]:
    simulate_fmu(path, stop_time=0.005, step_size=0.001)
print("ran")
"""


@pytest.mark.subprocess
@pytest.mark.slow
def test_no_access_to_freed_memory_in_pythonfmu_at_the_exit_of_fmpy(fmu_dir, tmp_path):
    """fmpy's simulate_fmu on the three Python FMUs of the car under valgrind memcheck:
    no invalid read or write inside a pythonfmu library (``finalizePythonInterpreter``
    decremented a count in the freed shared_ptr block at every exit before the FMUs
    released their state: 1 such read per run, in fmpy and in libcosimpy alike)."""
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed (memcheck shows the access at exit)")
    script = tmp_path / "child.py"
    script.write_text(VALGRIND_CHILD)
    fmus = [str(fmu_dir / n) for n in ("VehiclePlant.fmu", "MRDamper.fmu",
                                       "SuspensionController.fmu")]
    proc = subprocess.run(["valgrind", "--num-callers=8", sys.executable, str(script), *fmus],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONMALLOC": "malloc"})
    assert proc.returncode == 0 and "ran" in proc.stdout, proc.stderr[-3000:]
    assert "ERROR SUMMARY" in proc.stderr, proc.stderr[-3000:]
    bad = _invalid_accesses_in_fmu_libraries(proc.stderr)
    assert not bad, "\n\n".join(bad)


def _invalid_accesses_in_fmu_libraries(memcheck_log: str) -> list:
    """memcheck's reports of an invalid read, write or free whose innermost frame lies in
    a library unpacked from an FMU (``.../binaries/linux64/...``)."""
    return [m.group(0) for m in re.finditer(
        r"Invalid (?:read|write|free)[^\n]*\n[^\n]* at [^\n]*binaries/linux64/[^\n]*",
        memcheck_log)]
