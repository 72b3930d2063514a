"""What the tests of mr-cosim plot share (tests/unit/test_plot_cmd.py, on CSV files made
here, and tests/integration/test_plot_runs.py, on runs of the built FMUs): CSV files written
by fmpy.util.write_csv, the drawn lines of an axis, the one-line error of a refused command.
Importable as ``plot_helpers``: pytest puts tests/ on sys.path for tests/conftest.py."""
import numpy as np
from fmpy.util import write_csv

from cosim.cli.main import main


def structured(columns: dict) -> np.ndarray:
    names = list(columns)
    out = np.empty(len(columns["time"]), dtype=[(n, np.float64) for n in names])
    for n in names:
        out[n] = columns[n]
    return out


def sine_csv(path, n=1001, dt=0.01, extra=None):
    """A cross-check CSV of a 1.5 Hz sine and a cosine ramp, written by fmpy."""
    t = np.arange(n) * dt
    cols = {"time": t, "x": np.sin(2 * np.pi * 1.5 * t), "der(x)": np.cos(t) * t}
    cols.update(extra or {})
    write_csv(str(path), structured(cols))
    return path, cols


def drawn_lines(ax):
    return [ln for ln in ax.lines if len(ln.get_xdata())]


def error_line(capsys, argv) -> str:
    """The one line on stderr of a refused command (exit 2)."""
    code = main(["plot", *argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("mr-cosim plot: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err
