"""Progress as users expect it (issue 26, item 6): the bars draw on a terminal that reports
no size (under ``script``, ``stty cols 0 rows 0``: before, they drew nothing), and follow
one that does; ``compare`` says each stage on stderr (before: nothing for minutes). The
``docs`` stages: tests/test_docs.py (the evidence and convergence test)."""
import contextlib
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

_BARS = """
import numpy as np
from cosim.engine.observers import ProgressObserver
from cosim.runs.batch import progress_bar
steps = ProgressObserver(100, "run", enabled=None)  # None: on a terminal, as the CLI does
for k in range(1, 101):
    steps.observe(k, np.array([0.0]), np.zeros((1, 1)))
steps._bar.refresh()
steps.close()
runs = progress_bar(10, enabled=None, desc="sweep")
runs.update(10)
runs.refresh()
runs.close()
"""


def _frames(columns: int, folder: Path) -> dict:
    """The last frame of each bar that ``_BARS`` draws on a terminal of ``columns``."""
    if shutil.which("script") is None or shutil.which("stty") is None:
        pytest.skip("script and stty (util-linux, coreutils) are needed for a terminal")
    program = folder / "bars.py"
    program.write_text(_BARS)
    shell = f"stty cols {columns} rows {columns and 24}; {shlex.quote(sys.executable)} " \
            f"{shlex.quote(str(program))}"
    proc = subprocess.run(["script", "-qec", shell, os.devnull], cwd=ROOT,
                          capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stdout.decode(errors="replace")
    text = re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", proc.stdout.decode("utf-8"))
    frames = {}
    for frame in re.split(r"[\r\n]+", text):
        for unit, done in (("step", "100/100"), ("run", "10/10")):
            if done in frame and unit in frame:
                frames[unit] = frame
    return frames


@pytest.mark.subprocess
def test_a_terminal_of_no_size_gets_bars_of_80_columns(tmp_path):
    frames = _frames(0, tmp_path)
    assert set(frames) == {"step", "run"}, frames  # before: nothing was drawn at all
    assert {unit: len(f.rstrip()) for unit, f in frames.items()} == {"step": 80, "run": 80}
    assert all("100%" in f and "█" in f for f in frames.values()), frames


@pytest.mark.subprocess
def test_a_terminal_of_a_size_gets_bars_of_its_width(tmp_path):
    frames = _frames(50, tmp_path)
    # tqdm leaves the terminal's last column free (no wrap): 49 of 50
    assert {unit: len(f.rstrip()) for unit, f in frames.items()} == {"step": 49, "run": 49}


def test_compare_says_each_stage(system_ssp, tmp_path):
    from cosim.cli.main import main
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["compare", "--system", str(system_ssp), "--seeds", "2", "--duration",
                     "0.05", "--out", str(tmp_path / "c")])
    assert code == 0, err.getvalue()
    assert err.getvalue().splitlines() == [
        "compare: 6 runs (passive, skyhook, combined on 2 roads of 0.05 s) in this process",
        "compare: the metrics and spectra of the runs",
        f"compare: the report and figures into {tmp_path / 'c'}"]
