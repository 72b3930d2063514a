"""The co-simulation against the monolithic reference (scipy, no FMI): within 1 %."""
import pytest

from cosim.studies.compare import convergence

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


@pytest.mark.parametrize("scenario", ["passive", "combined"])
def test_rms_metrics_agree_within_one_percent_at_the_default_step(system_ssp, scenario):
    # 20 s: the on/off controller makes runs chaotic, so only long-run RMS values are
    # comparable (round-off moves 1 s metrics by ~0.3 %, 20 s metrics by ~0.03 %)
    conv = convergence(system_ssp, steps=(0.001,), duration=20.0, scenario=scenario)
    row = conv["steps"][0]
    for name in ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms"):
        assert abs(row[f"{name}_rel_error"]) < 0.01, (name, row)


def test_the_error_shrinks_with_the_step(system_ssp):
    conv = convergence(system_ssp, steps=(0.0005, 0.002, 0.005), duration=5.0,
                       scenario="passive")
    errors = [r["body_acc_rms_series_rel_error"] for r in conv["steps"]]
    assert errors == sorted(errors) and errors[0] < 0.5 * errors[-1]
