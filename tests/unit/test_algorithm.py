"""The stepping loop against fake slaves (no FMU): order, algorithms, initialisation, time."""
import math

import numpy as np
import pytest

from cosim.engine.algorithm import Route, SystemInputs, initialise, run_steps


class Integrator:
    """x' = gain * u, output x (no direct feed-through); logs every call."""

    def __init__(self, name, x0, gain, calls):
        self.name, self.x, self.gain, self.u, self.calls = name, x0, gain, 0.0, calls

    def set_inputs(self, values):
        self.calls.append(("set", self.name))
        self.u = float(values[0])

    def do_step(self, time, step):
        self.calls.append(("step", self.name))
        self.x += self.gain * self.u * step

    def get_outputs(self):
        self.calls.append(("get", self.name))
        return np.array([self.x])


class Gain:
    """y = k * u (direct feed-through)."""

    def __init__(self, name, k):
        self.name, self.k, self.u = name, k, 0.0

    def set_inputs(self, values):
        self.u = float(values[0])

    def do_step(self, time, step):
        pass

    def get_outputs(self):
        return np.array([self.k * self.u])


def oscillator(calls):
    # a' = -b, b' = a: values[0] = a, values[1] = b
    a = Integrator("a", 1.0, -1.0, calls)
    b = Integrator("b", 0.0, 1.0, calls)
    routes = [Route(a, np.array([1]), np.array([0])), Route(b, np.array([0]), np.array([1]))]
    return routes, np.array([1.0, 0.0])


def test_gauss_seidel_calls_each_slave_set_step_get_in_order():
    calls = []
    routes, values = oscillator(calls)
    run_steps(routes, values, 2, 0.1, "gauss-seidel")
    one = [("set", "a"), ("step", "a"), ("get", "a"), ("set", "b"), ("step", "b"), ("get", "b")]
    assert calls == one * 2


def test_jacobi_sets_all_steps_all_then_gets_all():
    calls = []
    routes, values = oscillator(calls)
    run_steps(routes, values, 1, 0.1, "jacobi")
    assert calls == [("set", "a"), ("set", "b"), ("step", "a"), ("step", "b"),
                     ("get", "a"), ("get", "b")]


def test_jacobi_is_explicit_euler_and_grows_as_analytic():
    # explicit Euler on the harmonic oscillator: |z_k| = (1 + h^2)^(k/2) exactly
    routes, values = oscillator([])
    h, n = 0.01, 500
    run_steps(routes, values, n, h, "jacobi")
    assert math.hypot(*values) == pytest.approx((1 + h * h) ** (n / 2), rel=1e-12)


def test_gauss_seidel_is_symplectic_euler_and_keeps_its_invariant():
    # symplectic Euler (a first, then b on the new a) conserves a^2 + b^2 - h a b exactly
    routes, values = oscillator([])
    h = 0.05
    run_steps(routes, values, 2000, h, "gauss-seidel")
    a, b = values
    assert a * a + b * b - h * a * b == pytest.approx(1.0, rel=1e-12)


def test_initialisation_propagates_a_chain_in_any_order():
    # source value 2 -> gain 3 -> gain 5: order given backwards still settles to 30
    g1, g2 = Gain("g1", 3.0), Gain("g2", 5.0)
    values = np.array([2.0, 0.0, 0.0])
    routes = [Route(g2, np.array([1]), np.array([2])), Route(g1, np.array([0]), np.array([1]))]
    initialise(routes, values)
    np.testing.assert_array_equal(values, [2.0, 6.0, 30.0])


def test_time_is_an_integer_step_count_and_external_inputs_arrive_each_point():
    seen = []

    class Watch:
        def observe(self, k, times, rows):
            seen.extend((k + j, t, row[0]) for j, (t, row) in enumerate(zip(times, rows)))

    external = SystemInputs([0], lambda start, stop: 10.0 * np.arange(start, stop)[:, None])
    routes, _ = oscillator([])
    values = np.zeros(2)
    run_steps(routes[:0], values, 1000, 0.001, "gauss-seidel", t0=0.5, inputs=external,
              observers=[Watch()], block=300)  # blocks of 300, 300, 300, 100 steps
    assert [k for k, _, _ in seen] == list(range(1, 1001))
    assert seen[-1] == (1000, 0.5 + 1000 * 0.001, 10000.0)
    assert all(t == 0.5 + k * 0.001 for k, t, _ in seen)  # t0 + k h, never accumulated
    assert all(v == 10.0 * k for k, _, v in seen)  # the input of point k, seen at point k


class Ramp:
    """Source: output r(t) = t, stepped AFTER the integrator that reads it (it lags)."""

    name = "ramp"

    def __init__(self):
        self.t = 0.0

    def set_inputs(self, values):
        pass

    def do_step(self, time, step):
        self.t = time + step

    def get_outputs(self):
        return np.array([self.t])


def test_lagging_inputs_are_those_whose_source_steps_later():
    from cosim.engine.algorithm import lagging_inputs
    order = ["vehicle", "controller", "damper"]
    sources = [["damper", None, "vehicle"], ["vehicle"], ["vehicle", "controller"]]
    assert lagging_inputs(order, sources) == [[0, 2], [], []]


@pytest.mark.parametrize("extrapolate, expected", [
    (None, 0.5 * 1.0 ** 2 - 0.5 * 0.01),  # holding r(t_k): sum of h * k h = 1/2 - h/2
    ([0], 0.5 * 1.0 ** 2),  # midpoint extrapolation: the exact integral of t
])
def test_midpoint_extrapolation_integrates_a_lagging_ramp_exactly(extrapolate, expected):
    # x' = r(t) = t with r known only at t_k when x steps: x(1) = 1/2 exactly only if the
    # held value is r(t_k + h/2); the first step has no history and holds r(0) = 0.
    calls = []
    x = Integrator("x", 0.0, 1.0, calls)
    ramp = Ramp()
    values = np.array([0.0, 0.0])  # [x, r]
    routes = [Route(x, np.array([1]), np.array([0]), extrapolate=extrapolate),
              Route(ramp, np.array([], dtype=int), np.array([1]))]
    h = 0.01
    run_steps(routes, values, 100, h, "gauss-seidel")
    if extrapolate is None:
        assert values[0] == pytest.approx(expected, rel=1e-12)
    else:
        # exact after the first step, which holds r(0) = 0 instead of r(h/2) = h/2
        assert values[0] == pytest.approx(expected - h * h / 2, rel=1e-12)


def test_a_failing_slave_stops_the_loop_and_the_observers_keep_every_completed_step():
    from cosim.errors import CosimError

    class Failing(Gain):
        def do_step(self, time, step):
            if time >= 0.0045:
                raise CosimError(self.name, "fmi2DoStep", 2, time, "no")

    seen = []

    class Watch:
        def observe(self, k, times, rows):
            seen.extend(times)

    values = np.array([1.0, 0.0])
    routes = [Route(Failing("g", 2.0), np.array([0]), np.array([1]))]
    with pytest.raises(CosimError, match="at t=0.005 s") as info:
        run_steps(routes, values, 20, 0.001, observers=[Watch()], block=3, core="python")
    assert seen == pytest.approx([0.001 * k for k in range(1, 6)])  # steps 1..5 completed
    assert info.value.loop == "python"


def test_the_metrics_of_blocks_equal_a_row_by_row_accumulation_bit_for_bit():
    import math

    from cosim.car.metrics import HEADLINE, MetricsAccumulator
    rows = np.random.default_rng(7).normal(size=(2500, 3)) * [1.0, 1e-3, 1e3]
    signals = ["vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi"]
    sumsq, peak = np.zeros(3), np.zeros(3)  # the plain running sums, one sample at a time
    for row in rows:
        sumsq += row * row
        peak = np.maximum(peak, np.abs(row))
    blocks = MetricsAccumulator(signals, HEADLINE[:6])
    for start in range(0, 2500, 700):
        blocks.add_rows(rows[start:start + 700])
    got = blocks.result()
    for j, name in enumerate(("body", "pitch", "roll")):  # ==: the same floating-point sums
        assert got[f"{name}_acc_rms"] == math.sqrt(sumsq[j] / 2500)
        assert got[f"{name}_acc_peak"] == peak[j]
    assert got["body_acc_rms"] == pytest.approx(np.sqrt(np.mean(rows[:, 0] ** 2)))


def test_core_names_are_checked():
    routes, values = oscillator([])
    with pytest.raises(ValueError, match="core must be one of auto, c, python but was 'fast'"):
        run_steps(routes, values, 1, 0.1, core="fast")
    with pytest.raises(ValueError, match="core 'c'"):  # fake slaves have no FMI functions
        run_steps(routes, values, 1, 0.1, core="c")


def _core_arguments(**changes):
    """A one-route plan for _mrsc_stepcore.run whose pointers are not called (n = 0) unless
    a test asks for steps; every array as run_steps builds it."""
    z = np.zeros
    args = dict(ptrs=np.ones((1, 10), dtype=np.uint64),
                meta=np.array([[1, 0, 1, 0, 0, 0, 0, 0] + [0] * 9], dtype=np.int64),
                in_idx=np.array([0], dtype=np.int64), in_vr=z(1, np.uint32),
                out_idx=np.array([1], dtype=np.int64), out_vr=z(1, np.uint32),
                ext_pos=z(0, np.int64), prev=z(0), in_work=z(2), out_work=z(2), values=z(2),
                algorithm=0, t0=0.0, h=0.001, k0=0, n=0, sys_slots=z(0, np.int64),
                sys_rows=z(0), rec=z(0), fmi_ns=z(1, np.int64), timed=False,
                in_factor=np.ones(1), in_offset=z(1), int_work=z(2, np.int32),
                str_idx=z(0, np.int64), str_vr=z(0, np.uint32), str_work=z(1, np.uint64),
                strings=[])
    args.update(changes)
    return list(args.values())


@pytest.mark.parametrize("changes, message", [
    (dict(in_idx=np.array([7], dtype=np.int64)), "route 0 has an index outside its arrays"),
    (dict(meta=np.array([[3, 0, 1, 0, 0, 0, 0, 0] + [0] * 9], dtype=np.int64)),
     "route 0 has an index outside its arrays"),
    # an Integer count above the inputs, a String index outside the list of strings
    (dict(meta=np.array([[1, 0, 1, 0, 0, 0, 0, 0, 2] + [0] * 8], dtype=np.int64)),
     "route 0 has an index outside its arrays"),
    (dict(meta=np.array([[1, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0]],
                        dtype=np.int64), str_idx=np.array([3], dtype=np.int64),
          str_vr=np.zeros(1, np.uint32)), "route 0 has an index outside its arrays"),
    (dict(in_factor=np.ones(0)), "route 0 has an index outside its arrays"),
    (dict(h=0.0), r"h must be > 0 \(was 0.0\)"),
    (dict(h=-0.001), r"h must be > 0 \(was -0.001\)"),
    (dict(h=float("nan")), r"h must be > 0 \(was nan\)"),
    (dict(algorithm=2), r"algorithm 0 or 1 \(was 2\)"),
    (dict(n=2, rec=np.zeros(3)), "rec must hold at least 4 items"),
    (dict(ptrs=np.zeros((1, 10), dtype=np.uint64)), "route 0 has a null function"),
    (dict(sys_slots=np.array([9], dtype=np.int64)), "system input slot 9 is outside the 2"),
])
def test_the_compiled_loop_refuses_a_bad_plan_by_name(changes, message):
    from cosim.engine.core import compiled_core
    core = compiled_core()
    if core is None:
        pytest.skip("the compiled loop is not installed")
    with pytest.raises(ValueError, match=message):
        core.run(*_core_arguments(**changes))
    assert core.run(*_core_arguments()) == (0, 0, -1, -1)  # the plan as built: nothing to do
