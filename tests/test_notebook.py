"""docs/worked_example.ipynb runs from top to bottom in a fresh Jupyter kernel of this Python
(nbclient + ipykernel, the test extras), on FMUs built by the code under test, and prints
what it says it prints; it is stored without outputs."""
import json
import os
import sys
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "worked_example.ipynb"

nbformat = pytest.importorskip("nbformat", reason="the test extras (nbformat) are not installed")


def test_the_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    for cell in code:
        assert cell.outputs == [] and cell.execution_count is None, cell.source[:60]


def _kernel(tmp_path: Path, cwd: Path):
    """A started kernel of this very interpreter (its own kernelspec, so that no other
    'python3' kernel installed on the machine is picked up), or a skip that says why."""
    pytest.importorskip("ipykernel", reason="the test extras (ipykernel) are not installed")
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager
    spec = tmp_path / "kernels" / "mrsc-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "mr-cosim test", "language": "python"}))
    # local sockets where their path fits (about 100 bytes), else TCP on the loopback
    ipc = os.name == "posix" and len(str(tmp_path / "ipc")) < 80
    km = KernelManager(kernel_name="mrsc-test",
                       kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(spec.parent)]),
                       transport="ipc" if ipc else "tcp",
                       ip=str(tmp_path / "ipc") if ipc else "127.0.0.1")
    try:
        km.start_kernel(cwd=str(cwd))
        kc = km.client()
        kc.start_channels()
        try:
            kc.wait_for_ready(timeout=120)
        finally:
            kc.stop_channels()
    except Exception as exc:  # no kernel here: say so, never pass silently
        if km.has_kernel:
            km.shutdown_kernel(now=True)
        pytest.skip(f"a Jupyter kernel cannot be started here ({type(exc).__name__}: {exc})")
    return km


@pytest.mark.slow
@pytest.mark.fmu
def test_the_worked_example_runs_and_prints_metrics_with_units(system_ssp, tmp_path):
    from nbclient import NotebookClient
    project = tmp_path / "project"  # what the notebook looks for: fmus/FullVehicle.ssp
    project.mkdir()
    (project / "fmus").symlink_to(system_ssp.parent, target_is_directory=True)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    km = _kernel(tmp_path, project)
    try:
        NotebookClient(nb, km=km, timeout=300, allow_errors=False,
                       resources={"metadata": {"path": str(project)}}).execute()
    finally:
        km.shutdown_kernel(now=True)
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs if o.output_type == "stream")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors

    out = project / "results" / "worked_example"
    summaries = {s: json.loads((out / s / "summary.json").read_text())
                 for s in ("passive", "combined")}
    assert all(v["status"] == "ok" and v["settings"]["scenario"] == s
               for s, v in summaries.items())
    # the table shows what the runs stored, each metric with its unit
    for name, unit in (("body_acc_rms", "m/s^2"), ("pitch_acc_rms", "rad/s^2"),
                       ("tyre_load_rms", "N"), ("susp_travel_peak", "m")):
        p, c = (summaries[s]["metrics"][name] for s in ("passive", "combined"))
        row = next(line for line in text.splitlines() if line.startswith(name + " "))
        assert row.split()[1:3] == [f"{p:.4g}", f"{c:.4g}"] and row.endswith("  " + unit), row
    for name, unit in (("body_acc_wk_rms", "m/s^2"), ("body_acc_wk_vdv", "m/s^1.75"),
                       ("roll_acc_we_rms", "rad/s^2")):
        row = next(line for line in text.splitlines() if line.startswith(name + " "))
        assert row.endswith("  " + unit), row
    png = out / "passive_vs_combined.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    shown = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
             if o.output_type == "execute_result" and "image/png" in o.get("data", {})]
    assert len(shown) == 1
