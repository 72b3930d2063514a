"""Controller swap: another tool's controller FMU in place of ours."""
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.car.experiment import run
from cosim.car.road import generate_road
from cosim.errors import SystemDescriptionError

pytestmark = pytest.mark.fmu
FIXTURES = Path(__file__).parent / "swap_fixtures"


def _build(tmp_path_factory, name):
    """Build a fixture script with plain pythonfmu (no model description completion)."""
    from pythonfmu import FmuBuilder
    out = tmp_path_factory.mktemp(name)
    script = out / f"{name}.py"
    shutil.copy(FIXTURES / f"{name}.py", script)
    path = FmuBuilder.build_FMU(script, dest=out)
    sys.modules.pop(name, None)
    return Path(path)


@pytest.fixture(scope="module")
def constant_controller(tmp_path_factory):
    return _build(tmp_path_factory, "ConstantCurrentController")


@pytest.fixture(scope="module")
def half_controller(tmp_path_factory):
    return _build(tmp_path_factory, "HalfController")


def test_a_swapped_in_constant_controller_equals_our_passive_strategy(system_ssp,
                                                                      constant_controller):
    # independent check: a foreign FMU that commands 0.3 A everywhere must give exactly what
    # our controller gives with strategy 0 (passive) at i_passive = 0.3 A, on the same road
    road = generate_road("D", 40.0, duration=1.001, dt=0.001, seed=4)
    theirs = run(system_ssp, scenario="skyhook", road=road, duration=1.0,
                 replace={"controller": constant_controller})
    ours = run(system_ssp, scenario="skyhook", road=road, duration=1.0,
               parameters={"controller.strategy": 0, "controller.i_passive": 0.3})
    for name in ("vehicle.a_g", "vehicle.alpha_phi", "damper_RL.F", "damper_FR.I_eff"):
        np.testing.assert_array_equal(theirs.data()[name], ours.data()[name])
    assert np.all(theirs.data()["controller.I_cmd_FL"] == 0.3)
    assert theirs.settings.replaced == {"controller": str(constant_controller)}


def test_a_controller_that_does_not_fit_is_refused_naming_each_variable(system_ssp,
                                                                        half_controller):
    with pytest.raises(SystemDescriptionError) as info:
        run(system_ssp, scenario="combined", road=None, duration=0.1,
            replace={"controller": half_controller})
    text = str(info.value)
    for missing in ("controller.alpha_phi", "controller.a_us_RR", "controller.defl_rate_FL"):
        assert missing in text
    assert "controller.a_g" not in text.replace("controller.a_g:", "")  # present: not named


def test_replace_names_an_unknown_component_or_a_missing_file(system_ssp, tmp_path):
    with pytest.raises(ValueError, match="unknown component.*'brakes'"):
        run(system_ssp, road=None, duration=0.1, replace={"brakes": tmp_path / "x.fmu"})
    with pytest.raises(FileNotFoundError, match="replace controller: no such FMU file"):
        run(system_ssp, road=None, duration=0.1, replace={"controller": tmp_path / "x.fmu"})


@pytest.mark.subprocess
def test_cli_replace(system_ssp, constant_controller, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", "--system", str(system_ssp), "--duration",
         "0.2", "--replace", f"controller={constant_controller}", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr
