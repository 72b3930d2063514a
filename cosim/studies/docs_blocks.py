"""The generated parts of README.md and docs/*.md: what each block is made from, and finding,
checking and rewriting them.

Every figure the documentation shows sits in a block between ``<!-- name:begin -->`` and
``<!-- name:end -->``, made by a function of this module from the output of the command
named beside it (`BLOCKS`). ``mr-cosim docs --write`` (`cosim.cli.docs`) rewrites every
block, ``mr-cosim docs`` says which are stale; tests/test_docs.py and tests/test_readme.py
regenerate them. The variable tables (``mr-cosim variables``) are made from the slaves'
``VARIABLES``.

The blocks take their figures from every layer below the command line (the FMUs' variable
tables, the validator's severities, the engine's limits, the car, the studies), and from
none of the command line itself: a block of a command's output is made from the function
that command prints (``identify-damper``: `cosim.studies.damper_identification.identification_text`),
so this module sits at the top of the studies and ``mr-cosim docs`` above it.
"""
from __future__ import annotations

import importlib
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from cosim.build.python_fmus import FMUS
from cosim.errors import UsageError
from cosim.build.fmi_glue.slave import item_list


def _slave_class(spec):
    return getattr(importlib.import_module(f"{spec.package}.{spec.script}"), spec.class_name)


def variable_table(class_name: str) -> str:
    """Markdown table: name, causality, unit, start, range (an enumeration: its items),
    description."""
    spec = next(s for s in FMUS if s.class_name == class_name)
    cls = _slave_class(spec)
    instance = cls(instance_name="docs")
    registered = {v.name: v for v in instance.vars.values()}
    rows = ["| name | causality | unit | start | range | description |",
            "|---|---|---|---|---|---|"]
    for var in cls.VARIABLES:
        start = ""
        if var.causality in ("parameter", "input"):
            value = registered[var.name].getter()
            start = str(value).lower() if isinstance(value, bool) else f"{float(value):g}"
        if var.enumeration is not None:  # the items, by name (what --set takes) and value
            start = next(f"{i.name} ({i.value})" for i in var.enumeration.items
                         if i.value == value)
            span = item_list(var.enumeration)
        elif var.min is not None or var.max is not None:
            # a min of the next double above 0 declares "> 0" (FMI's min is inclusive)
            above_zero = var.min is not None and var.min == math.nextafter(0.0, 1.0)
            lo = "" if var.min is None else ("0" if above_zero else f"{var.min:g}")
            hi = "" if var.max is None else f"{var.max:g}"
            span = f"{'(' if above_zero else '['}{lo}, {hi}]"
        else:
            span = ""
        rows.append(f"| `{var.name}` | {var.causality} | {var.unit or ''} | {start} | {span} | "
                    f"{var.description} |")
    return "\n".join(rows)


def fmu_names() -> list:
    return [s.class_name for s in FMUS]


# ------------------------------------------------------------------- the generated blocks
#: ``<!-- name:begin -->`` ... ``<!-- name:end -->``; the name is the block's key in BLOCKS.
MARKER = re.compile(r"<!-- ([a-z0-9-]+):begin -->\n(.*?)<!-- \1:end -->", re.S)
#: The paper's Sec. II.D: undamped natural frequencies [Hz], in the order of modal_analysis.
PAPER_MODES_HZ = (1.15, 1.21, 1.39, 6.31, 6.32, 6.78, 6.79)
#: The duration [s] of the libcosim example's run whose output the docs show.
LIBCOSIM_EXAMPLE_SECONDS = 2


@dataclass(frozen=True)
class Block:
    """A generated block: ``command`` is what its figures come from (the docs name it beside
    the block); ``make(sources)`` returns its Markdown; ``runs``: it runs the FMUs (seconds
    to a minute) rather than computing at once."""
    name: str
    command: str
    make: Callable
    runs: bool = False


#: What each source that runs the FMUs runs: the line `Sources` logs as it starts
STAGES = {
    "compare": "mr-cosim compare --seeds 5 (15 runs of 20 s)",
    "evidence": "mr-cosim compare --evidence (one change at a time, 3 seeds each)",
    "convergence": "mr-cosim compare --convergence --convergence-duration 20",
    "twins": "mr-cosim twins --seeds 5 (the Python FMUs against their native twins)",
    "libcosim": "docs/libcosim_example.py in libcosim",
}


class Sources:
    """What the blocks are made from, each computed once: the FMUs in ``fmus`` (what ``mr-cosim
    build`` wrote) and the runs of the commands the blocks name. ``log(line)``: a line as each
    source that runs the FMUs starts (`STAGES`) and when it is done, with its time."""

    def __init__(self, root, fmus=None, log: Optional[Callable[[str], None]] = None):
        self.root = Path(root)
        self.fmus = Path(fmus) if fmus is not None else self.root / "fmus"
        self.log = log
        self._done = {}

    def _once(self, key, compute):
        if key not in self._done:
            stage = STAGES.get(key) if self.log is not None else None
            if stage:
                self.log(f"docs: {stage} ...")
            started = time.perf_counter()
            self._done[key] = compute()
            if stage:
                self.log(f"docs: {key} done in {time.perf_counter() - started:.0f} s")
        return self._done[key]

    def _file(self, relative: str) -> Path:
        path = self.fmus / relative
        if not path.exists():
            raise FileNotFoundError(f"{path} is missing: run mr-cosim build first (the native "
                                    "twins need a C compiler)")
        return path

    def system(self) -> Path:
        return self._file("FullVehicle.ssp")

    def _compare(self):
        def compute():
            from cosim.studies.compare import compare
            from cosim.studies.compare_report import write_report
            result = compare(self.system(), seeds=5)
            with tempfile.TemporaryDirectory(prefix="mrsc_docs_") as tmp:
                report = write_report(result, Path(tmp), command="mr-cosim compare --seeds 5")
                return result.to_json(), report["report"].read_text(encoding="utf-8")
        return self._once("compare", compute)

    def compare_json(self) -> dict:
        """``mr-cosim compare --seeds 5``'s compare.json."""
        return self._compare()[0]

    def compare_report(self) -> str:
        """``mr-cosim compare --seeds 5``'s report.md."""
        return self._compare()[1]

    def evidence(self) -> list:
        """``mr-cosim compare --evidence``'s variants: ``[(label, CompareResult)]``."""
        from cosim.studies.compare import evidence
        return self._once("evidence", lambda: evidence(self.system(), seeds=3))

    def convergence(self) -> dict:
        """``mr-cosim compare --convergence --convergence-duration 20``'s study."""
        from cosim.studies.compare import convergence
        return self._once("convergence", lambda: convergence(self.system(), duration=20.0))

    def twins_markdown(self) -> str:
        def compute():
            from cosim.studies.twins import (NAMES, controlled_evidence, markdown, open_loop_evidence,
                                     passive_evidence)
            for name in NAMES:
                self._file(f"native/{name}.fmu")
            return markdown(open_loop_evidence(self.fmus), passive_evidence(self.fmus),
                            controlled_evidence(self.fmus, seeds=5), seeds=5)
        return self._once("twins", compute)

    def inverse_study(self) -> dict:
        """docs/inverse_study.json: the committed output of ``mr-cosim inverse
        docs/inverse_study.toml`` (the blocks read it; a test re-runs part of it)."""
        import json
        return self._once("inverse", lambda: json.loads(
            (self.root / "docs" / "inverse_study.json").read_text(encoding="utf-8")))

    def libcosim_output(self) -> str:
        return self._once("libcosim", lambda: libcosim_example_output(
            self.root / "docs" / "libcosim_example.py", self._file("FullVehicleRoad.ssp")))


def _compare_module():
    from cosim.studies import compare_report
    return compare_report


#: The command of the inverse study whose committed JSON its blocks are made from.
INVERSE_COMMAND = "mr-cosim inverse docs/inverse_study.toml"


def _inverse_module():
    from cosim.studies import inverse_report
    return inverse_report


def _fence(text: str, lang: str = "text") -> str:
    return f"```{lang}\n{text.rstrip()}\n```"


def libcosim_example_output(example: Path, road_ssp: Path,
                            seconds: float = LIBCOSIM_EXAMPLE_SECONDS) -> str:
    """What ``python docs/libcosim_example.py fmus/FullVehicleRoad.ssp SECONDS`` prints, in a
    Python that sees only its installed packages (libcosimpy), not this project's sources."""
    proc = subprocess.run([sys.executable, str(example), str(road_ssp), f"{seconds:g}"],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONPATH": ""}, cwd=road_ssp.parent)
    if proc.returncode != 0:
        raise RuntimeError(f"{example.name} failed (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-2000:]}")
    return proc.stdout


def report_sections(report: str) -> dict:
    """The parts of ``mr-cosim compare``'s report.md the docs show: ``compare`` (the settings,
    the table and its note) and ``compare-band`` (RMS below 3 Hz)."""
    head, _, rest = report.partition("\n## ")
    body = [line for line in head.splitlines()
            if not line.startswith("# ") and not line.startswith("Made by")]
    sections = {"compare": "\n".join(body).strip()}
    for part in ("## " + rest).split("\n## "):
        title, _, text = part.lstrip("# ").partition("\n")
        if title.startswith("Where the body modes are"):
            sections["compare-band"] = text.strip()
    return sections


# --------------------------------------------------------------------------- the makers
def variables_markdown(_sources=None) -> str:
    """What ``mr-cosim variables`` prints: the variable tables of every FMU."""
    return "\n\n".join(f"### {n}\n\n{variable_table(n)}" for n in fmu_names())


def _modes(_sources) -> str:
    from vehicle_fmu.physics import modal_analysis
    rows = ["| mode | this model [Hz] | paper [Hz] |", "|---|---|---|"]
    for mode, paper in zip(modal_analysis(), PAPER_MODES_HZ):
        rows.append(f"| {mode.label} | {mode.frequency_hz:.3f} | {paper:.2f} |")
    return "\n".join(rows)


def _passive_covariance(_sources) -> str:
    from cosim.studies.compare import PAPER
    from cosim.studies.damper_identification import stationary_covariance
    rms = stationary_covariance()
    rows = ["| RMS, passive car, class D, 40 km/h | covariance analysis | the paper (one 20 s "
            "run) |", "|---|---|---|"]
    for label, output, metric in (("body heave acceleration [m/s^2]", "a_g", "body_acc_rms"),
                                  ("pitch acceleration [rad/s^2]", "alpha_theta",
                                   "pitch_acc_rms"),
                                  ("roll acceleration [rad/s^2]", "alpha_phi", "roll_acc_rms")):
        rows.append(f"| {label} | {rms[output]:.3f} | {PAPER['passive'][metric]:.4f} |")
    return "\n".join(rows)


def _static_loads(_sources) -> str:
    from vehicle_fmu.physics import VehicleParams, static_equilibrium
    _, loads = static_equilibrium(VehicleParams())
    return (f"Static wheel loads per corner (`vehicle_fmu.physics.static_equilibrium`): "
            f"{loads[0]:.0f} N front, {loads[2]:.0f} N rear.")


def observer_response(frequency_hz: float = 1.2) -> dict:
    """Gain and phase lead of the observer's integrators against the true integral at
    ``frequency_hz``, and the phase of its low-pass (the formulas of controller_fmu.observer's
    docstring, at the default ObserverParams)."""
    import cmath
    from controller_fmu.observer import ObserverParams
    p = ObserverParams()
    s = 2j * math.pi * frequency_hz
    wc, wp = 2 * math.pi * p.f_c, 2 * math.pi * p.f_lowpass
    velocity = s * s / (s + wc) ** 2  # H_v(s) / (1/s)
    angle = s ** 3 / (s + wc) ** 3  # H_v(s) H_a(s) / (1/s^2)
    lowpass = wp ** 2 / (s * s + math.sqrt(2) * wp * s + wp ** 2)
    deg = 180 / math.pi
    return {"f_c": p.f_c, "f_lowpass": p.f_lowpass,
            "velocity": (abs(velocity), cmath.phase(velocity) * deg),
            "angle": (abs(angle), cmath.phase(angle) * deg),
            "lowpass_deg": cmath.phase(lowpass) * deg}


def _observer_response(_sources) -> str:
    r = observer_response(1.2)
    return "\n".join([
        f"| at 1.2 Hz, f_c = {r['f_c']:g} Hz | gain | phase lead [deg] |", "|---|---|---|",
        f"| acceleration -> velocity, H_v | {r['velocity'][0]:.3f} | {r['velocity'][1]:.1f} |",
        f"| acceleration -> angle, H_v H_a | {r['angle'][0]:.3f} | {r['angle'][1]:.1f} |",
        f"| the {r['f_lowpass']:g} Hz low-pass, on both | | {r['lowpass_deg']:.1f} |"])


def _identify_damper(_sources) -> str:
    from cosim.studies.damper_identification import identification, identification_text
    return _fence(identification_text(identification()))


def _severities(_sources) -> str:
    from cosim.validation import severity_table
    return severity_table()


def _paper_errata(_sources) -> str:
    from cosim.studies.compare import PAPER_ERRATA
    return "\n".join(f"- **{where}**: {what}." for where, what in PAPER_ERRATA)


def _example(name: str):
    """The block of a tested example file ``docs/<name>``: its text as it is."""
    def block(sources) -> str:
        text = (sources.root / "docs" / name).read_text(encoding="utf-8")
        return f"```python\n{text}```"
    return block


def _limits(_sources) -> str:
    from cosim.engine import archive
    from cosim.car import road
    from cosim.engine.limits import ENV_MAX_MEMORY_BYTES
    from cosim.runs import spec

    def size(n):
        return archive.format_bytes(n).split("(")[-1].rstrip(")")
    return "\n".join([
        "| environment variable | default | what it limits |", "|---|---|---|",
        f"| `{archive.ENV_MAX_UNPACKED_BYTES}` | {size(archive.DEFAULT_MAX_UNPACKED_BYTES)} | "
        "the unpacked size of an SSP or FMU archive |",
        f"| `{archive.ENV_MAX_COMPRESSION_RATIO}` | {archive.DEFAULT_MAX_COMPRESSION_RATIO:g} | "
        f"the compression ratio of an entry that unpacks to more than "
        f"{size(archive.LARGE_ENTRY_BYTES)} |",
        f"| (none) | {size(archive.LARGE_ENTRY_BYTES)} | what the entries compressed above "
        "the ratio may unpack to together (a padded zip bomb) |",
        f"| `{ENV_MAX_MEMORY_BYTES}` | see `cosim.engine.limits.max_memory_bytes` | the rows of a run "
        "recorded in memory (the Python API without an output folder); a generated road "
        f"({road.ROAD_BYTES_PER_SAMPLE} bytes a sample while it is made) and the coherent "
        "road's spectral grid; the rows of a road CSV or `--input` table as they are read |",
        f"| (none) | {road.COHERENT_MAX_TERMS:,} (`cosim.car.road.COHERENT_MAX_TERMS`) | the "
        "cross-spectrum terms (aliases x frequencies) of a coherent road |",
        f"| `{spec.ENV_MAX_RUNS}` | {spec.DEFAULT_MAX_RUNS:,} | the runs of one sweep, counted "
        "as the product of its lists (and samples) before it is expanded |"])


def glance(doc: dict) -> str:
    """The README's results at a glance, from ``mr-cosim compare``'s compare.json."""
    from cosim.studies.compare import PAPER
    from cosim.studies.compare_report import mean_std_text
    c3 = ("passive", "skyhook", "combined")
    ctl, red = doc["controllers"], doc["reductions_vs_passive_percent"]
    band, m = doc["band_limited"], "body_acc_rms"
    b = "body_acc_rms_0_3hz"

    def pct(stat):
        return f"{stat['mean']:+.1f} ± {stat['std']:.1f}"

    rows = ["| RMS body heave acceleration | passive | skyhook | combined |",
            "|---|---|---|---|",
            "| whole band [m/s^2] | " + " | ".join(mean_std_text(ctl[c][m]) for c in c3) + " |",
            "| the paper's, one road [m/s^2] | "
            + " | ".join(f"{PAPER[c][m]:.4g}" for c in c3) + " |",
            "| reduction against passive [%] | | "
            + " | ".join(pct(red[c][m]) for c in c3[1:]) + " |",
            "| the paper's reduction [%] | | " + " | ".join(
                f"{PAPER['reductions_vs_passive_percent'][c][m]:+.1f}" for c in c3[1:]) + " |",
            f"| below {band['band_hz']:g} Hz, the body modes [m/s^2] | "
            + " | ".join(mean_std_text(band[c][b]) for c in c3) + " |",
            f"| reduction against passive below {band['band_hz']:g} Hz [%] | | "
            + " | ".join(pct(band[c][b + "_reduction_percent"]) for c in c3[1:]) + " |"]
    s, paired = doc["settings"], doc["paired_combined_minus_skyhook"][m]
    seeds = doc["seeds"]
    rows += ["", f"Mean ± standard deviation over {len(seeds)} roads (seeds "
             f"{', '.join(map(str, seeds))}), ISO 8608 class {s['road_class']}, "
             f"{s['speed_kmh']:g} km/h, {s['duration']:g} s each. Combined minus skyhook on "
             f"the same road: {paired['mean']:+.3g} ± {paired['std']:.2g} m/s^2."]
    return "\n".join(rows)


BLOCKS = {b.name: b for b in (
    Block("variables", "mr-cosim variables", variables_markdown),
    Block("validate-severities", "cosim.validation.severity_table()", _severities),
    Block("modes", "mr-cosim modes", _modes),
    Block("passive-covariance", "cosim.studies.damper_identification.stationary_covariance()",
          _passive_covariance),
    Block("static-loads", "vehicle_fmu.physics.static_equilibrium", _static_loads),
    Block("identify-damper", "mr-cosim identify-damper", _identify_damper),
    Block("observer-response", "cosim.studies.docs_blocks.observer_response(1.2)", _observer_response),
    Block("paper-errata", "cosim.studies.compare.PAPER_ERRATA", _paper_errata),
    Block("limits", "cosim.engine.archive", _limits),
    Block("libcosim-example", "docs/libcosim_example.py", _example("libcosim_example.py")),
    Block("simulate-ssp-example", "docs/simulate_ssp_example.py",
          _example("simulate_ssp_example.py")),
    Block("inverse-runs", INVERSE_COMMAND,
          lambda src: _inverse_module().runs_markdown(src.inverse_study())),
    Block("inverse-statement", INVERSE_COMMAND,
          lambda src: _inverse_module().statement_markdown(src.inverse_study())),
    Block("inverse-table", INVERSE_COMMAND,
          lambda src: _inverse_module().table_markdown(src.inverse_study())),
    Block("glance", "mr-cosim compare --seeds 5",
          lambda src: glance(src.compare_json()), runs=True),
    Block("compare", "mr-cosim compare --seeds 5",
          lambda src: report_sections(src.compare_report())["compare"], runs=True),
    Block("compare-band", "mr-cosim compare --seeds 5",
          lambda src: report_sections(src.compare_report())["compare-band"], runs=True),
    Block("compare-evidence", "mr-cosim compare --evidence",
          lambda src: _compare_module().evidence_table(src.evidence()), runs=True),
    Block("convergence", "mr-cosim compare --convergence --convergence-duration 20",
          lambda src: _compare_module().convergence_table(src.convergence()), runs=True),
    Block("twins", "mr-cosim twins", lambda src: src.twins_markdown(), runs=True),
    Block("libcosim-output",
          f"python docs/libcosim_example.py fmus/FullVehicleRoad.ssp {LIBCOSIM_EXAMPLE_SECONDS}",
          lambda src: _fence(src.libcosim_output()), runs=True),
)}


# ------------------------------------------------------------------- reading and writing
def doc_files(root) -> list:
    """README.md and every docs/*.md of the repository at ``root``."""
    root = Path(root)
    readme = root / "README.md"
    if not readme.exists():
        raise FileNotFoundError(f"{readme} not found: run mr-cosim docs in the repository's "
                                "root folder, or give it with --root")
    return [readme] + sorted((root / "docs").glob("*.md"))


def find_blocks(root) -> list:
    """``[(path, name, current text)]`` of every generated block, in file order; an unknown
    block name is an error."""
    found = []
    for path in doc_files(root):
        for match in MARKER.finditer(path.read_text(encoding="utf-8")):
            name = match.group(1)
            if name not in BLOCKS:
                raise UsageError(f"{path}: unknown generated block {name!r}; the blocks are "
                                 f"{', '.join(BLOCKS)}")
            found.append((path, name, match.group(2)))
    return found


def _selected(root, names=None, runs: bool = True) -> list:
    blocks = find_blocks(root)
    if names:
        unknown = [n for n in names if n not in BLOCKS]
        if unknown:
            raise UsageError(f"unknown block {unknown[0]!r}; the blocks are {', '.join(BLOCKS)}")
        blocks = [b for b in blocks if b[1] in names]
    return [b for b in blocks if runs or not BLOCKS[b[1]].runs]


def stale_blocks(root, names=None, runs: bool = True, sources: Optional[Sources] = None) -> list:
    """``[(path, name, current, generated)]`` of the blocks whose text is not what their
    maker gives now."""
    sources = sources or Sources(root)
    out = []
    for path, name, current in _selected(root, names, runs):
        generated = BLOCKS[name].make(sources)
        if current.strip() != generated.strip():
            out.append((path, name, current, generated))
    return out


def write_blocks(root, names=None, runs: bool = True, sources: Optional[Sources] = None) -> list:
    """Rewrite the stale blocks in place; returns ``[(path, name)]`` of those rewritten."""
    stale = stale_blocks(root, names, runs, sources)
    by_file = {}
    for path, name, _, generated in stale:
        by_file.setdefault(path, {})[name] = generated
    for path, new in by_file.items():
        def put(match, new=new):
            name = match.group(1)
            if name not in new:
                return match.group(0)
            return f"<!-- {name}:begin -->\n{new[name].strip()}\n\n<!-- {name}:end -->"
        path.write_text(MARKER.sub(put, path.read_text(encoding="utf-8")), encoding="utf-8")
    return [(path, name) for path, name, _, _ in stale]


def stale_message(root, path, name) -> str:
    return (f"{Path(path).relative_to(root)}: the block '{name}' is not what "
            f"{BLOCKS[name].command} gives now; run: mr-cosim docs --write --block {name}")
