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


# ------------------------------------------------------------- telling colours apart
#: Machado, Oliveira & Fernandes (2009), "A physiologically-based model for simulation of
#: color vision deficiency", IEEE TVCG 15(6), Table 1 at severity 1.0: the dichromat's view
#: of a colour, applied to linear sRGB.
MACHADO_2009 = {
    "normal": np.eye(3),
    "protanopia": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                            [-0.003882, -0.048116, 1.051998]]),
    "deuteranopia": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                              [-0.011820, 0.042940, 0.968881]]),
    "tritanopia": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                            [0.004733, 0.691367, 0.303900]]),
}


def on_white(rgba) -> np.ndarray:
    """The sRGB colour an RGBA colour shows on a white page."""
    from matplotlib.colors import to_rgba
    r, g, b, a = to_rgba(rgba)
    return np.array([r, g, b]) * a + (1.0 - a)


def _lab(srgb) -> np.ndarray:
    """CIE 1976 L*a*b* (D65) of an sRGB colour (IEC 61966-2-1, CIE 15)."""
    c = np.asarray(srgb, dtype=float)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ lin / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def seen_as(srgb, vision: str) -> np.ndarray:
    """An sRGB colour as a reader with ``vision`` (a key of :data:`MACHADO_2009`) sees it."""
    c = np.asarray(srgb, dtype=float)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    lin = np.clip(MACHADO_2009[vision] @ lin, 0.0, 1.0)
    return np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)


def colour_distance(a, b, vision: str = "normal") -> float:
    """CIE76 colour difference ΔE*ab of two sRGB colours as ``vision`` sees them (about
    2.3 is the smallest difference a reader notices; 10 and more is told apart at a
    glance)."""
    return float(np.linalg.norm(_lab(seen_as(a, vision)) - _lab(seen_as(b, vision))))


def min_distance(colours) -> tuple:
    """``(ΔE, vision, i, j)`` of the two ``colours`` (sRGB) closest for any vision."""
    best = (np.inf, "", -1, -1)
    for vision in MACHADO_2009:
        for i in range(len(colours)):
            for j in range(i + 1, len(colours)):
                d = colour_distance(colours[i], colours[j], vision)
                best = min(best, (d, vision, i, j))
    return best


def description_only_fmu(path, variables) -> str:
    """An FMU file that holds only a modelDescription.xml (FMI 2.0) declaring
    ``variables``: ``[(name, unit or None, description)]``, each a Real output; enough for
    a reader of model descriptions (fmpy's read_model_description), nothing to run."""
    import zipfile
    units = sorted({u for _, u, _ in variables if u})
    unit_defs = "".join(f'<Unit name="{u}"/>' for u in units)
    svs = []
    outputs = []
    for k, (name, unit, text) in enumerate(variables, start=1):
        attr = f' unit="{unit}"' if unit else ""
        svs.append(f'<ScalarVariable name="{name}" valueReference="{k}" causality="output" '
                   f'variability="continuous" description="{text}"><Real{attr}/>'
                   "</ScalarVariable>")
        outputs.append(f'<Unknown index="{k}"/>')
    xml = ('<?xml version="1.0" encoding="UTF-8"?>\n'
           '<fmiModelDescription fmiVersion="2.0" modelName="Sine" guid="{00000000-0000-0000'
           '-0000-000000000001}" numberOfEventIndicators="0">'
           '<CoSimulation modelIdentifier="Sine"/>'
           f"<UnitDefinitions>{unit_defs}</UnitDefinitions>" if units else "")
    if not units:
        xml = ('<?xml version="1.0" encoding="UTF-8"?>\n'
               '<fmiModelDescription fmiVersion="2.0" modelName="Sine" guid="{00000000-0000-'
               '0000-0000-000000000001}" numberOfEventIndicators="0">'
               '<CoSimulation modelIdentifier="Sine"/>')
    xml += (f"<ModelVariables>{''.join(svs)}</ModelVariables><ModelStructure><Outputs>"
            f"{''.join(outputs)}</Outputs></ModelStructure></fmiModelDescription>")
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
    return str(path)
