"""compare --evidence's roll table by road mode (cosim.studies.compare_report.road_evidence_table), on
hand-made results whose numbers are worked out by hand."""
from cosim.studies.compare import CompareResult, evidence_variants
from cosim.studies.compare_report import evidence_table, road_evidence_table
from cosim.car.metrics import METRIC_NAMES


def _result(mode, roll, parameters=None):
    """Two seeds; ``roll[c]`` the two roll_acc_rms values of controller c, every other
    metric 1.0; band RMS = half the full-band value."""
    runs = {c: [{**{m: 1.0 for m in METRIC_NAMES}, "roll_acc_rms": r} for r in roll[c]]
            for c in roll}
    band = {c: [{"body_acc_rms_0_3hz": 0.5, "pitch_acc_rms_0_3hz": 0.5,
                 "roll_acc_rms_0_3hz": r / 2} for r in roll[c]] for c in roll}
    settings = {"road_mode": mode, "parameters": dict(parameters or {})}
    return CompareResult((1, 2), settings, runs, band=band)


def test_road_table_rows_in_mode_order_with_hand_worked_numbers():
    coherent = _result("coherent", {"passive": [1.0, 1.0], "skyhook": [1.1, 1.3],
                                    "combined": [1.0, 1.2]})
    delayed = _result("delayed", {"passive": [2.0, 2.0], "skyhook": [1.0, 1.0],
                                  "combined": [1.0, 1.0]})
    tuned = _result("delayed", {"passive": [9.0, 9.0], "skyhook": [9.0, 9.0],
                                "combined": [9.0, 9.0]}, parameters={"controller.alpha": 0.5})
    table = road_evidence_table([("shipped", delayed), ("tuned", tuned),
                                 ("coherent road", coherent)])
    lines = table.splitlines()
    rows = [ln for ln in lines if ln.startswith("| delayed") or ln.startswith("| coherent")]
    assert [r.split(":")[0] for r in rows] == ["| delayed", "| coherent"]  # mode order
    assert "9" not in rows[0].split("|")[2]  # the variant with parameters is left out
    # coherent: skyhook reductions 100 (1 - 1.1) = -10, 100 (1 - 1.3) = -30: -20 +- 14.1;
    # combined 0 and -20: -10 +- 14.1; paired combined - skyhook -0.1, -0.1: -0.1 +- 0;
    # band reduction = full-band one (band = half of each): -10 +- 14.1
    cells = [c.strip() for c in rows[1].split("|")[1:-1]]
    assert cells[1:] == ["1 ± 0", "1.2 ± 0.14", "1.1 ± 0.14", "-20.0 ± 14.1", "-10.0 ± 14.1",
                         "-0.1 ± 0", "-10.0 ± 14.1"]
    assert "seeds 1, 2" in lines[-1]
    # evidence_table ends with it; no road variant: no table
    only = [("coherent road", coherent)]
    assert evidence_table(only).endswith("\n\n" + road_evidence_table(only))
    assert road_evidence_table([("tuned", tuned)]) == ""


def test_evidence_variants_have_the_three_road_modes():
    modes = [kw.get("road_mode", "delayed") for label, kw in evidence_variants()
             if "parameters" not in kw]
    assert modes == ["delayed", "independent", "coherent"]
