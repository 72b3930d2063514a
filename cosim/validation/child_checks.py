"""The behavioural checks the child makes, group by group (`RUNNERS`, one function per group
of `cosim.validation.catalogue.GROUPS`): the lifecycle with the simulation, the FMU state,
two instances, determinism, and the probes of calls the importer may not make. One reason
to change: what the FMU is asked to do and how its answers are judged.
"""
from __future__ import annotations

import ctypes
import math
import os
from contextlib import contextmanager
from typing import Callable, Dict, List, Optional, Sequence

from cosim.validation.catalogue import GROUPS
from cosim.validation.child_fmu import (CheckFailed, Context, FATAL, Instance, Skipped, WARNING,
                                      clip, fmt_g, status_name)
from cosim.validation.child_protocol import emit


#: Every function of FMI 2.0 for Co-Simulation (FMI 2.0.4 headers/fmi2Functions.h).
CS_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep",
    "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus")


def _first_difference(a: Sequence[tuple], b: Sequence[tuple], names: Sequence[str],
                      with_init: bool = False) -> str:
    """The first output that differs between two runs, or "". ``with_init``: the first row
    of each run holds the outputs after initialisation."""
    for k, (ra, rb) in enumerate(zip(a, b)):
        for name, x, y in zip(names, ra, rb):
            if x != y and not (isinstance(x, float) and isinstance(y, float)
                               and math.isnan(x) and math.isnan(y)):
                when = ("after initialisation" if with_init and k == 0 else
                        f"after step {k if with_init else k + 1}")
                return f"{name} {when}: {x!r} then {y!r}"
    if len(a) != len(b):
        return f"{len(a)} rows then {len(b)}"
    return ""


class Group:
    """Runs the checks of one group and writes them to the protocol."""

    def __init__(self, ctx: Context, name: str):
        self.ctx, self.name = ctx, name
        self.passed: Dict[str, bool] = {}

    def check(self, name: str, fn: Callable[[], str], requires: Sequence[str] = (),
              unless: Optional[str] = None) -> bool:
        """Run ``fn`` as the check ``name``; ``requires`` names earlier checks that must have
        passed, ``unless`` is a reason to skip. True if it passed. ``fn`` returns the
        message, or ``(message, returned status)`` for a probe."""
        assert name in GROUPS[self.name], name
        if self.ctx.fatal:
            return self._result(name, "skip", "not run: an FMI call returned fmi2Fatal "
                                              f"(during {self.ctx.fatal}); no FMI function "
                                              "may be called again in this process")
        if self.ctx.blocked and self.name != "lifecycle":
            return self._result(name, "skip", f"not run: {self.ctx.blocked}")
        missing = [r for r in requires if not self.passed.get(r)]
        if missing:
            return self._result(name, "skip", f"not run: needs {missing[0]!r} to pass")
        if unless:
            return self._result(name, "skip", unless)
        emit({"start": name})
        returned = None
        try:
            message = fn()
            if isinstance(message, tuple):
                message, returned = message
            status = "pass"
        except Probed as e:
            status, message, returned = "fail", str(e), e.returned
        except Skipped as e:
            status, message = "skip", f"not run: {e}"
        except CheckFailed as e:
            status, message = "fail", str(e)
        except Exception as e:  # fmpy raising something else, or a checker bug: a finding
            status, message = "fail", f"{type(e).__name__}: {clip(e, 500)}"
        return self._result(name, status, message or "", returned)

    def _result(self, name: str, status: str, message: str, returned=None) -> bool:
        self.passed[name] = status == "pass"
        event = {"result": name, "status": status, "message": message}
        if returned is not None:
            event["returned"] = returned
        emit(event)
        return status == "pass"


class Probed(CheckFailed):
    """A probe failed; ``returned`` is the status name the probed call returned."""

    def __init__(self, message: str, returned: str):
        super().__init__(message)
        self.returned = returned


class _OutputLimits:
    """Watches the outputs of the simulation for values the FMU is not expected to give:
    NaN or infinity, a value outside the declared [min, max], an enumeration value that
    is no item (first occurrence per output)."""

    def __init__(self, ctx: Context):
        self.names = ctx.out_names
        self.limits = []
        for v in ctx.outputs:
            dt = getattr(v, "declaredType", None)
            lo = v.min if v.min is not None else getattr(dt, "min", None)
            hi = v.max if v.max is not None else getattr(dt, "max", None)
            items = None
            if v.type == "Enumeration" and dt is not None and getattr(dt, "items", None):
                items = {int(it.value) for it in dt.items}
            numeric = v.type in ("Real", "Integer", "Enumeration")
            self.limits.append((v.type == "Real",
                                float(lo) if numeric and lo is not None else None,
                                float(hi) if numeric and hi is not None else None, items))
        self.found: Dict[str, str] = {}

    def watch(self, t: float, row: tuple) -> None:
        for name, x, (real, lo, hi, items) in zip(self.names, row, self.limits):
            if name in self.found or x is None or isinstance(x, (str, bool)):
                continue
            if real and not math.isfinite(x):
                self.found[name] = f"{name} is {x} at t={fmt_g(t)}"
            elif lo is not None and x < lo - 1e-9 * max(1.0, abs(lo)):
                self.found[name] = f"{name} = {x!r} < min = {lo:g} at t={fmt_g(t)}"
            elif hi is not None and x > hi + 1e-9 * max(1.0, abs(hi)):
                self.found[name] = f"{name} = {x!r} > max = {hi:g} at t={fmt_g(t)}"
            elif items is not None and int(x) not in items:
                self.found[name] = f"{name} = {x!r} is no item of its enumeration at t={fmt_g(t)}"


class _CsvWriter:
    """The simulated outputs as an FMI cross-check CSV, in the FMU Compliance Checker's
    format: quoted names, "time" first, Reals as %.16E, Booleans 1/0, CR LF.

    A file it cannot write (no such folder, no permission, a full disk) is the checker's
    failure, not the FMU's: ``error`` says what went wrong, writing stops, and the
    simulation goes on."""

    def __init__(self, path: str, ctx: Context):
        self.path, self.error, self.file = path, None, None
        self.kinds = [v.type for v in ctx.outputs]
        names = ["time"] + ctx.out_names
        try:
            self.file = open(path, "w", encoding="utf-8", newline="")
        except OSError as e:
            self._failed(e)
            return
        self._write(",".join('"' + n.replace('"', '""') + '"' for n in names) + "\r\n")

    def _failed(self, e: OSError) -> None:
        from cosim.engine.lifecycle import os_error_message
        self.error = os_error_message(e, f"cannot write the output CSV {self.path}")
        if self.file is not None:
            try:
                self.file.close()
            except OSError:
                pass
            self.file = None

    def _write(self, text: str) -> None:
        if self.file is None:
            return
        try:
            self.file.write(text)
        except OSError as e:
            self._failed(e)

    def row(self, t: float, values: tuple) -> None:
        if self.file is None:
            return
        cells = ["%.16E" % t]
        for kind, x in zip(self.kinds, values):
            if kind == "Real":
                cells.append("%.16E" % x)
            elif kind == "Boolean":
                cells.append("1" if x else "0")
            elif kind == "String":
                cells.append('"' + (x or "").replace('"', '""') + '"')
            else:
                cells.append("%d" % x)
        self._write(",".join(cells) + "\r\n")

    def close(self) -> None:
        if self.file is not None:
            try:
                self.file.close()
            except OSError as e:
                self.file = None
                self._failed(e)
            self.file = None


def lifecycle(ctx: Context, g: Group) -> None:
    a = Instance(ctx, "validate_a")
    first: List[tuple] = []  # outputs after initialisation, then after each step
    limits = _OutputLimits(ctx)
    n, short = ctx.steps, ctx.short

    def exported():
        from fmpy import platform, sharedLibraryExtension
        path = os.path.join(ctx.unzip, "binaries", platform,
                            ctx.cs.modelIdentifier + sharedLibraryExtension)
        ctx.doing(f"loading {os.path.basename(path)} with ctypes")
        try:
            lib = ctypes.CDLL(path)
        except OSError as e:
            raise CheckFailed(f"cannot load the shared library: {clip(e, 500)}")
        missing = [f for f in CS_FUNCTIONS if not hasattr(lib, f)]
        if missing:
            raise CheckFailed(f"{len(missing)} of the {len(CS_FUNCTIONS)} functions of FMI 2.0 "
                              f"for Co-Simulation are not exported: {', '.join(missing)}")
        return f"all {len(CS_FUNCTIONS)} functions of FMI 2.0 for Co-Simulation are exported"

    def version():
        v, p = a.load()
        problems = []
        if v != "2.0":
            problems.append(f"fmi2GetVersion returned {v!r}, not '2.0'")
        if p != "default":
            problems.append(f"fmi2GetTypesPlatform returned {p!r}, not 'default' (the "
                            "standard fmi2TypesPlatform.h, which this checker uses)")
        if problems:
            raise CheckFailed("; ".join(problems))
        return f"fmi2GetVersion {v}, fmi2GetTypesPlatform {p}"

    def initialise():
        a.enter_exit()
        return (f"fmi2EnterInitializationMode, {ctx.describe_inputs()} in Initialization "
                "Mode, fmi2ExitInitializationMode: fmi2OK")

    def outputs():
        first.append(a.outputs("after initialisation"))
        limits.watch(ctx.t0, first[0])
        k = len(first[0])
        return "the FMU has no outputs" if not k else \
            f"{k} output{'s' if k != 1 else ''} read after initialisation"

    def simulate():
        writer = _CsvWriter(ctx.plan["csv"], ctx) if ctx.plan.get("csv") else None

        def on_row(t, row):
            limits.watch(t, row)
            if writer is not None:
                writer.row(t, row)
        try:
            if writer is not None and first:
                writer.row(ctx.t0, first[0])
            first.extend(a.run(0, n, on_row))
            e = a.ended
            if e is not None and e.last is not None and e.last > e.t + 1e-12 * max(1.0, abs(e.t)):
                # the FMU got past the refused step's start: its outputs at the time it
                # reached (what fmpy's simulate_fmu records too)
                on_row(e.last, a.outputs(f"after fmi2Discard at t={fmt_g(e.last)}", quiet=True))
        finally:
            if writer is not None:
                writer.close()
                if writer.error:  # the checker's failure: the parent exits 3, the FMU passes
                    emit({"tool_error": writer.error})
        stop = ctx.end_of(n - 1)
        text = (f"{n} step{'s' if n != 1 else ''} of {ctx.h:g} s from t={fmt_g(ctx.t0)} to "
                f"{fmt_g(stop)} s ({ctx.plan.get('source', 'plan')})")
        if ctx.last_step != ctx.h and n > 1:
            text += f", the last {ctx.last_step:.6g} s long to end on the stop time"
        if a.ended is not None:
            e = a.ended
            text += (f"; the FMU ended the run itself at t={fmt_g(e.time)}, in the step from "
                     f"t={fmt_g(e.t)} after {e.k} of these steps (fmi2Discard with "
                     "fmi2Terminated, §4.2.3)")
        return f"{text}; {ctx.describe_inputs()}; outputs read after each step"

    def self_termination():
        e = a.ended
        if e is None:
            return "the FMU did not end the run itself (no fmi2Discard)"
        text = (f"the FMU ended the run itself at t={fmt_g(e.time)}, after {e.k} steps: "
                f"{e.describe()}")
        if e.last is not None and not (e.t - 1e-9 * max(1.0, abs(e.t)) <= e.last
                                       <= e.t + ctx.step_of(e.k) * (1 + 1e-9)):
            text += (f"; fmi2LastSuccessfulTime {fmt_g(e.last)} lies outside the refused step "
                     f"[{fmt_g(e.t)}, {fmt_g(e.t + ctx.step_of(e.k))}]")
        return text

    def output_values():
        if limits.found:
            shown = list(limits.found.values())
            raise CheckFailed(f"{len(shown)} output{'s' if len(shown) != 1 else ''} took a "
                              f"value the FMU is not expected to return: " + "; ".join(shown[:10]))
        return "every Real output finite, every output within its min/max"

    def terminate():
        a.terminated = True  # whatever it returns, not again
        a.ok("fmi2Terminate", a.slave.terminate)
        return "fmi2OK after the simulation"

    def reset():
        sim_end = a.ended
        a.ok("fmi2Reset", a.slave.reset)  # allowed after fmi2Error and when terminated too
        a.initialised = a.errored = a.terminated = False
        a.ended = None
        a.start()
        again = [a.outputs("after initialisation")] + a.run(0, short)
        again_end = a.ended
        if again_end is not None and (sim_end is None or again_end.k != sim_end.k):
            before = (f"the first run went on to step {min(short, n)}" if sim_end is None
                      else f"the first run ended itself after {sim_end.k} steps")
            raise CheckFailed(f"after fmi2Reset the FMU ended the run itself after "
                              f"{again_end.k} steps ({again_end.describe()}); {before}")
        diff = _first_difference(first[:short + 1], again, ctx.out_names, with_init=True)
        if diff:
            raise CheckFailed(f"after fmi2Reset the same inputs gave other outputs than the "
                              f"first run: {diff}")
        return (f"fmi2Reset, setupExperiment, initialisation and {short} steps again: the "
                "same outputs as the simulation")

    def free():
        a.close()
        return "fmi2FreeInstance returned"

    for name, fn, needs in (("exported functions", exported, ()),
                            ("version and platform", version, ("exported functions",)),
                            ("instantiate", a.instantiate, ("version and platform",))):
        if not g.check(name, fn, requires=needs) and not ctx.blocked:
            ctx.blocked = f"{name!r} failed"
    g.check("setupExperiment", lambda: (a.setup(), "fmi2OK")[1], requires=("instantiate",))
    g.check("initialisation", initialise, requires=("setupExperiment",))
    g.check("outputs", outputs, requires=("initialisation",))
    g.check("simulation", simulate, requires=("outputs",))
    g.check("self-termination", self_termination, requires=("simulation",))
    g.check("output values", output_values, requires=("simulation",))
    g.check("terminate", terminate, unless=(
        "not run: the instance is not initialised" if not a.initialised else
        "not run: an earlier call returned fmi2Error, after which fmi2Terminate may not be "
        "called (§2.1.6)" if a.errored else None))
    g.check("reset", reset, requires=("simulation",))
    g.check("free", free, unless=None if a.instantiated else
            "not run: there is no instance to free")


def _state_round_trip(ctx: Context, name: str, save: Callable, restore: Callable,
                      what: str) -> str:
    """Run ``n`` steps, ``save(inst)``, ``n`` steps, ``restore(inst, saved)``, the same ``n``
    steps again; the two runs must agree. Each check has an instance of its own, so no
    earlier check leaves it at a time it does not expect. An FMU that ends the run itself
    during the first ``n`` steps (after ``m``) is saved after ``m // 2`` steps instead, in a
    new instance; both runs after the save must then end at the same step."""
    n = ctx.short
    lead = n
    for attempt in (1, 2, 3):
        inst = Instance(ctx, name)
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
                inst.run(0, lead)
            if inst.ended is not None:
                done = inst.ended.k
                if attempt == 1 and done >= 2:
                    lead = done // 2
                    continue
                raise Skipped(f"the FMU ended the run itself after {done} step"
                              f"{'s' if done != 1 else ''}, too early to save a state in "
                              "between")
            saved = save(inst)
            once = inst.run(lead, n)
            once_end, inst.ended = inst.ended, None
            if once_end is not None and not once and attempt < 3 and lead >= 2:
                lead //= 2  # it ended right after the save: save earlier
                continue
            restore(inst, saved)
            again = inst.run(lead, n)
            again_end = inst.ended
            diff = _first_difference(once, again, ctx.out_names)
            if diff:
                raise CheckFailed(f"after {what} the same {n} steps gave other outputs: "
                                  f"{diff}")
            if (once_end is None) != (again_end is None):
                first, second = (("ended itself", "did not") if once_end is not None else
                                 ("did not end itself", "did"))
                raise CheckFailed(f"after {what} the FMU {second} where the first run "
                                  f"{first}")
            text = (f"saved after {lead} steps, {len(once)} steps, restored, the same "
                    f"{len(again)} steps: identical outputs")
            if once_end is not None:
                text += f", both runs ended by the FMU itself at t={fmt_g(once_end.time)}"
            return text
        finally:
            inst.close()
    raise AssertionError("unreachable")


def fmu_state(ctx: Context, g: Group) -> None:
    def save_state(inst):
        return inst.ok("fmi2GetFMUstate", inst.slave.getFMUstate)

    def restore_state(inst, saved):
        inst.ok("fmi2SetFMUstate", inst.slave.setFMUstate, saved)
        inst.ok("fmi2FreeFMUstate", inst.slave.freeFMUstate, saved)

    def save_serialized(inst):
        saved = inst.ok("fmi2GetFMUstate", inst.slave.getFMUstate)
        blob = inst.ok("fmi2SerializeFMUstate", inst.slave.serializeFMUstate, saved)
        inst.ok("fmi2FreeFMUstate", inst.slave.freeFMUstate, saved)
        return blob

    def restore_serialized(inst, blob):
        restored = inst.ok("fmi2DeSerializeFMUstate", inst.slave.deSerializeFMUstate, blob)
        inst.ok("fmi2SetFMUstate", inst.slave.setFMUstate, restored)
        inst.ok("fmi2FreeFMUstate", inst.slave.freeFMUstate, restored)

    def state():
        return _state_round_trip(ctx, "validate_state", save_state, restore_state,
                                 "fmi2SetFMUstate")

    def serialized():
        size = []

        def save(inst):
            blob = save_serialized(inst)
            size.append(len(blob))
            return blob
        text = _state_round_trip(ctx, "validate_serialized", save, restore_serialized,
                                 "a serialize/deserialize round trip")
        return text.replace("saved after", f"serialized to {size[-1]} bytes after", 1)

    g.check("FMU state", state, unless=None if ctx.cs.canGetAndSetFMUstate else
            "the FMU does not claim canGetAndSetFMUstate")
    g.check("serialized FMU state", serialized, unless=(
        "the FMU does not claim both canGetAndSetFMUstate and canSerializeFMUstate"
        if not (ctx.cs.canSerializeFMUstate and ctx.cs.canGetAndSetFMUstate) else None))


def _once_per_process(ctx: Context) -> Optional[str]:
    if ctx.cs.canBeInstantiatedOnlyOncePerProcess:
        return "the FMU declares canBeInstantiatedOnlyOncePerProcess"
    return None


def instances(ctx: Context, g: Group) -> None:
    def two():
        a, b = Instance(ctx, "validate_a"), Instance(ctx, "validate_b")
        n = ctx.short
        try:
            for inst in (a, b):
                inst.instantiate()
            for inst in (a, b):
                inst.start()
            b0 = b.outputs("of validate_b after initialisation")
            a_rows = a.run(0, n)
            b1 = b.outputs(f"of validate_b after {n} steps of validate_a")
            diff = _first_difference([b0], [b1], ctx.out_names)
            if diff:
                raise CheckFailed(f"stepping validate_a changed the outputs of validate_b: "
                                  f"{diff.replace(' after step 1', '')}")
            b_rows = b.run(0, n)
            diff = _first_difference(a_rows, b_rows, ctx.out_names)
            if diff:
                raise CheckFailed(f"two instances given the same inputs gave different "
                                  f"outputs: {diff}")
        finally:
            for inst in (a, b):
                inst.close()
        ended = "" if a.ended is None else f" (the FMU ended both runs itself at t=" \
                                           f"{fmt_g(a.ended.time)})"
        return (f"validate_a and validate_b at once: stepping one leaves the other's outputs "
                f"alone, and both give the same outputs over {len(a_rows)} steps{ended}")

    g.check("two instances", two, unless=_once_per_process(ctx))


def determinism(ctx: Context, g: Group) -> None:
    def fresh_run(name):
        inst = Instance(ctx, name)
        try:
            inst.instantiate()
            inst.start()
            return [inst.outputs("after initialisation")] + inst.run(0, ctx.short)
        finally:
            inst.close()

    def check():
        one = fresh_run("validate_run1")
        two = fresh_run("validate_run2")
        diff = _first_difference(one, two, ctx.out_names, with_init=True)
        if diff:
            raise CheckFailed(f"two fresh runs with the same inputs gave different outputs: "
                              f"{diff}")
        return f"two fresh runs of {ctx.short} steps with the same inputs: identical outputs"

    g.check("determinism", check, unless=_once_per_process(ctx))


@contextmanager
def _getting_there():
    """The calls that lead to the state a probe is about: their failure says so."""
    try:
        yield
    except CheckFailed as e:
        raise CheckFailed(f"could not get to the state to probe: {e}") from None


def _expect_refusal(inst: Instance, what: str, fn: Callable, *args, when: str):
    """A probe: the call must return an error status (fmi2Discard, fmi2Error or fmi2Fatal);
    ``(message, status name)``, or `Probed`."""
    status, _, log = inst.call(what, fn, *args)
    name = status_name(status)
    if status <= WARNING:
        raise Probed(f"{what} {when} returned {name}, not an error status{log}", name)
    note = (" (an error status, but fmi2Fatal gives up every instance of the FMU in the "
            "process where fmi2Error would do)" if status == FATAL else "")
    return f"{what} {when} returned {name}{note}{log}", name


def doStep_before_initialisation(ctx: Context, g: Group) -> None:
    def before_init():
        inst = Instance(ctx, "validate_wrong_state")
        try:
            with _getting_there():
                inst.instantiate()
            return _expect_refusal(inst, "fmi2DoStep", inst.slave.doStep, ctx.t0, ctx.h, False,
                                   when="right after fmi2Instantiate")
        finally:
            inst.close()

    g.check("doStep before initialisation", before_init)


def doStep_after_terminate(ctx: Context, g: Group) -> None:
    def after_terminate():
        inst = Instance(ctx, "validate_wrong_state")
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
                inst.step(0)
                inst.ok("fmi2Terminate", inst.slave.terminate)
                inst.terminated = True
            return _expect_refusal(inst, "fmi2DoStep", inst.slave.doStep,
                                   ctx.end_of(0), ctx.h, False,
                                   when="after fmi2Terminate")
        finally:
            inst.close()

    g.check("doStep after terminate", after_terminate)


def negative_step_size(ctx: Context, g: Group) -> None:
    def negative_step():
        inst = Instance(ctx, "validate_invalid")
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
            return _expect_refusal(inst, f"fmi2DoStep(t={fmt_g(ctx.t0)}, h={-ctx.h:g})",
                                   inst.slave.doStep, ctx.t0, -ctx.h, False,
                                   when="with a negative step size")
        finally:
            inst.close()

    g.check("negative step size", negative_step)


def unknown_value_reference(ctx: Context, g: Group) -> None:
    def unknown_vr():
        inst = Instance(ctx, "validate_invalid")
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
            return _expect_refusal(inst, f"fmi2GetReal(vr={ctx.unknown_vr})",
                                   inst.slave.getReal, [ctx.unknown_vr],
                                   when="of a value reference no variable has")
        finally:
            inst.close()

    g.check("unknown value reference", unknown_vr)


RUNNERS = {"lifecycle": lifecycle, "FMU state": fmu_state, "two instances": instances,
           "determinism": determinism,
           "doStep before initialisation": doStep_before_initialisation,
           "doStep after terminate": doStep_after_terminate,
           "negative step size": negative_step_size,
           "unknown value reference": unknown_value_reference}

assert set(RUNNERS) == set(GROUPS)
