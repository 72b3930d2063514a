"""The README's set-up commands work as written; the blocks of README.md and docs/
that come from the main job's run and from the twins' evidence match them."""
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _code_blocks():
    return re.findall(r"```bash\n(.*?)```", README, flags=re.S)


def test_readme_has_the_two_setup_commands_and_ci_runs_the_test_one():
    blocks = [b.strip() for b in _code_blocks()]
    main, tests = blocks[0], blocks[1]
    assert main.startswith("python -m pip install . && mr-cosim ")
    assert tests == 'python -m pip install ".[test]" && python -m pytest'
    assert tests in (ROOT / ".ci" / "run").read_text()


@pytest.mark.subprocess
@pytest.mark.slow
def test_main_job_commands_of_the_readme_run(tmp_path):
    """Run every `mr-cosim ...` of the main-job command, in an empty folder."""
    exe = shutil.which("mr-cosim")
    if exe is None:
        pytest.skip("mr-cosim is not installed (pip install . puts it on PATH)")
    main = _code_blocks()[0].strip()
    commands = [c.strip() for c in main.split("&&")][1:]
    assert commands and all(c.startswith("mr-cosim ") for c in commands)
    for command in commands:
        proc = subprocess.run(command.split(), cwd=tmp_path, capture_output=True, text=True,
                              timeout=600, env=dict(os.environ))
        assert proc.returncode == 0, f"{command}\n{proc.stdout}\n{proc.stderr}"
    assert (tmp_path / "fmus" / "VehiclePlant.fmu").exists()
    assert (tmp_path / "fmus" / "FullVehicle.ssp").exists()
    doc = json.loads((tmp_path / "results" / "compare" / "compare.json").read_text())
    assert set(doc["controllers"]) == {"passive", "skyhook", "combined"}
    assert (tmp_path / "results" / "compare" / "fig9_psd.png").exists()
    # a second build is incremental and says so
    proc = subprocess.run([exe, "build"], cwd=tmp_path, capture_output=True, text=True)
    assert "up to date" in proc.stdout and "built " not in proc.stdout
    _check_the_compare_blocks_and_claims(doc, (tmp_path / "results" / "compare" / "report.md")
                                         .read_text(encoding="utf-8"))


#: mr-cosim with dask hidden (``import dask`` fails, as where the [dask] extra is not
#: installed): what ``python -m pip install .`` alone gives
_WITHOUT_DASK = ("import sys; sys.modules['dask'] = sys.modules['distributed'] = None; "
                 "from cosim.cli.main import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.subprocess
def test_the_main_job_needs_no_extra(system_ssp, tmp_path):
    """``pip install .`` installs what the main job's commands use: modes and compare (on a
    short road) run without dask, which is the extra [dask] of the sweeps; build needs no
    more than what builds the ``system_ssp`` fixture."""
    main = _code_blocks()[0].strip()
    assert main.startswith("python -m pip install . && ")  # no extra named
    for args in (["modes"], ["compare", "--system", str(system_ssp), "--seeds", "1",
                             "--duration", "0.05", "--out", str(tmp_path / "compare")]):
        proc = subprocess.run([sys.executable, "-c", _WITHOUT_DASK, *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"{args}\n{proc.stdout}\n{proc.stderr}"
    assert (tmp_path / "compare" / "compare.json").is_file()


def _block(name: str) -> str:
    from cosim.studies.docs_blocks import find_blocks
    return next(text for _, n, text in find_blocks(ROOT) if n == name).strip()


def _check_the_compare_blocks_and_claims(doc: dict, report: str):
    """The README's results at a glance and the tables of docs/results.md are what the main
    job's compare printed, and the claims docs/results.md makes about them hold."""
    from cosim.studies.docs_blocks import glance, report_sections
    sections = report_sections(report)
    for name, made in (("glance", glance(doc)), ("compare", sections["compare"]),
                       ("compare-band", sections["compare-band"])):
        assert _block(name) == made.strip(), (
            f"the block '{name}' is not what mr-cosim compare --seeds 5 gives now; run: "
            f"mr-cosim docs --write --block {name}")
    paired, red = doc["paired_combined_minus_skyhook"], doc["reductions_vs_passive_percent"]
    for m in ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms"):
        # combined beats skyhook on the same road, by more than the spread of the difference
        assert paired[m]["mean"] < 0 and -paired[m]["mean"] > paired[m]["std"], m
    for m in ("body_acc_peak", "pitch_acc_peak", "roll_acc_peak"):
        assert paired[m]["mean"] < 0, m
    band = doc["band_limited"]
    for c in ("skyhook", "combined"):
        for m in ("body_acc_rms_0_3hz", "pitch_acc_rms_0_3hz", "roll_acc_rms_0_3hz"):
            assert band[c][m + "_reduction_percent"]["mean"] > 10, (c, m)  # the body modes
        for m in ("body_acc_rms", "roll_acc_rms"):
            assert red[c][m]["mean"] < 0, (c, m)  # the whole band: not better than passive
    for m in ("tyre_load_rms", "susp_travel_peak"):
        assert 0 < red["combined"][m]["mean"] < 15, m  # a few percent better than passive


@pytest.mark.subprocess
def test_modes_json_prints_the_frequencies_ascending():
    import json
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "modes", "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert len(data["frequencies_hz"]) == len(data["modes"]) == 7
    assert data["frequencies_hz"] == sorted(data["frequencies_hz"])
    assert data["modes"][:3] == ["heave", "pitch", "roll"]
    # the mode shapes the text shows (before: dropped), each an eigenvector of the undamped
    # system: K phi = omega^2 M phi, checked on the model's own M and K
    import numpy as np
    from vehicle_fmu.physics import VehicleParams, system_matrices
    assert data["dofs"] == ["z_g", "theta", "phi", "z_us_FL", "z_us_FR", "z_us_RL",
                            "z_us_RR"]
    assert data["dof_units"] == ["m", "rad", "rad", "m", "m", "m", "m"]
    M, _C, K, _B = system_matrices(VehicleParams())[:4]
    for f, shape in zip(data["frequencies_hz"], data["shapes"]):
        phi = np.array(shape)
        assert max(abs(phi)) == pytest.approx(1.0)
        assert K @ phi == pytest.approx((2 * np.pi * f) ** 2 * (M @ phi), rel=1e-6,
                                        abs=1e-6 * np.abs(K @ phi).max())


@pytest.mark.slow
@pytest.mark.native
def test_the_twins_tables_in_the_docs_are_what_mr_cosim_twins_prints(twins_evidence):
    """The equivalence evidence of the native twins (docs/interop.md), regenerated by its
    command's code from the session's evidence."""
    from cosim.studies.twins import markdown
    e = twins_evidence
    table = markdown(e["open_loop"], e["passive"], e["controlled"], seeds=e["seeds"])
    assert _block("twins") == table.strip(), (
        "the block 'twins' is not what mr-cosim twins gives now; run: "
        "mr-cosim docs --write --block twins")


@pytest.mark.subprocess
def test_the_installed_package_has_every_module_of_the_source_tree(tmp_path):
    """What pip installed (run from a folder that is not the checkout, so that the checkout's
    cosim/ is not on sys.path) holds every module of cosim/ and of the FMU packages."""
    script = ("import importlib, json, pkgutil\n"
              "names = []\n"
              "for top in ('cosim', 'vehicle_fmu', 'damper_fmu', 'controller_fmu', 'road_fmu'):\n"
              "    pkg = importlib.import_module(top)\n"
              "    names += [top] + [m.name for m in pkgutil.walk_packages(pkg.__path__, top + '.')]\n"
              "print(json.dumps(sorted(names)))\n")
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode == 0, proc.stderr
    installed = set(json.loads(proc.stdout))
    source = set()
    for base, tops in ((ROOT, ("cosim",)), (ROOT / "src", ("vehicle_fmu", "damper_fmu",
                                                         "controller_fmu", "road_fmu"))):
        for top in tops:
            for path in (base / top).rglob("*.py"):
                parts = path.relative_to(base).with_suffix("").parts
                source.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    assert source - installed == set(), "not installed: pyproject.toml's package list"


# ------------------------------------------------------------------------ the public face
def _python_sources() -> dict:
    """The Python the README and the worked example show: ``{where: source}``."""
    out = {f"README.md block {i}": block
           for i, block in enumerate(re.findall(r"```python\n(.*?)```", README, flags=re.S))}
    nb = json.loads((ROOT / "docs" / "worked_example.ipynb").read_text(encoding="utf-8"))
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            out[f"worked_example.ipynb cell {i}"] = "".join(cell["source"])
    return out


def test_the_readme_and_the_notebook_use_only_the_public_face():
    """Every import of the package they show is ``from cosim import ...`` of a public name."""
    import ast

    import cosim
    sources = _python_sources()
    assert any(k.startswith("README") for k in sources) and len(sources) > 3
    seen = set()
    for where, source in sources.items():
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cosim"):
                assert node.module == "cosim", f"{where}: from {node.module} import ..."
                names = {a.name for a in node.names}
                assert names <= set(cosim.__all__), f"{where}: {names - set(cosim.__all__)}"
                seen |= names
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("cosim") for a in node.names), where
    assert {"run", "RoadSpec", "plot"} <= seen


@pytest.mark.fmu
@pytest.mark.slow
def test_the_readme_python_example_runs(system_ssp, tmp_path, monkeypatch):
    """The README's Python block as it is written, in a folder whose fmus/ holds the built
    system; the figure it writes is a PNG and the metric it reads has its unit."""
    (tmp_path / "fmus").symlink_to(system_ssp.parent, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    block = re.findall(r"```python\n(.*?)```", README, flags=re.S)[0]
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    result = scope["result"]
    assert result.status == "ok" and result.units["body_acc_rms"] == "m/s^2"
    assert 0.1 < result.metrics["body_acc_rms"] < 10.0  # a class D road at 40 km/h: ~1 m/s^2
    assert (tmp_path / "combined.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
