"""The behavioural checks, parent side: start the child process (`cosim.validation.child`) in
a temporary folder of its own, read its protocol, turn a crash, a hang or fmi2Fatal into a
failed check and run the groups left in a new child; then the checks derived from what the
children saw (`derived_checks`). One reason to change: how the parent drives the child.
"""
from __future__ import annotations

import collections
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

from cosim.validation.catalogue import BEHAVIOUR_CHECKS, GROUPS, MULTI_INSTANCE_GROUPS, PROBE_GROUPS
from cosim.validation.model import Model
from cosim.errors import ToolError
from cosim.validation.records import Checks, check_result, listing


#: Prefix of the temporary folders the child processes extract FMUs into.
TEMP_PREFIX = "mrsc_validate_"


def temporary_folder() -> Path:
    """A new temporary folder of this run; `ToolError` naming the folder if it cannot be
    made."""
    import tempfile

    from cosim.engine.lifecycle import make_temporary_directory, os_error_message
    try:
        return make_temporary_directory("validate")
    except OSError as e:
        raise ToolError(os_error_message(
            e, f"cannot make a temporary folder in {tempfile.gettempdir()}",
            "set TMPDIR to a folder you may write to")) from None


def _signal_text(returncode: int) -> str:
    try:
        return f"signal {-returncode} {signal.Signals(-returncode).name}"
    except ValueError:
        return f"signal {-returncode}"


def _pump(stream, sink: Callable[[Optional[str]], None]) -> None:
    try:
        for raw in iter(stream.readline, b""):
            sink(raw.decode("utf-8", errors="replace"))
    finally:
        sink(None)


class _ChildRun:
    """One child process over some groups: its protocol events, how it ended."""

    def __init__(self):
        self.events: List[Tuple[float, dict]] = []
        self.returncode: Optional[int] = None
        self.timed_out = False
        self.file_timed_out = False
        self.stderr_tail: collections.deque = collections.deque(maxlen=40)


def _child_env() -> dict:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])  # the folder that holds cosim/
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is not None:
        return
    try:
        if os.name == "posix":
            os.killpg(proc.pid, signal.SIGKILL)  # the child's own session: it and what it started
        else:
            proc.kill()
    except (ProcessLookupError, PermissionError):
        pass


def _run_child(fmu: Path, groups: List[str], plan: dict, timeout: float,
               file_deadline: float) -> _ChildRun:
    from cosim.engine.lifecycle import check_signals
    run = _ChildRun()
    workdir = str(temporary_folder())
    proc = None
    try:
        plan_file = Path(workdir) / "plan.json"
        plan_file.write_text(json.dumps(plan), encoding="utf-8")
        cmd = [sys.executable, "-m", "cosim.validation.child", str(fmu.resolve()),
               "--workdir", workdir, "--plan", str(plan_file), "--groups", ",".join(groups)]
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, cwd=workdir, env=_child_env(),
                                start_new_session=(os.name == "posix"))
        lines: queue.Queue = queue.Queue()
        readers = [threading.Thread(target=_pump, args=(proc.stdout, lines.put), daemon=True),
                   threading.Thread(target=_pump, args=(proc.stderr, lambda line: line is not None
                                    and line.strip() and run.stderr_tail.append(line.rstrip())),
                                    daemon=True)]
        for r in readers:
            r.start()
        deadline = min(time.monotonic() + timeout, file_deadline)
        while True:
            # SIGINT/SIGTERM (deferred by cosim.engine.lifecycle): stop here; the finally below ends
            # the child and removes its folder
            check_signals(f"while checking {fmu.name}")
            try:
                line = lines.get(timeout=min(0.2, max(0.0, deadline - time.monotonic())))
            except queue.Empty:
                if time.monotonic() < deadline:
                    continue
                run.timed_out = True
                run.file_timed_out = deadline >= file_deadline
                _kill(proc)
                break
            if line is None:
                break
            if '"doing"' in line[:12]:  # the most frequent event: keep only the last
                try:
                    event = json.loads(line)
                except ValueError:
                    continue
                if run.events and "doing" in run.events[-1][1]:
                    run.events[-1] = (time.monotonic(), event)
                else:
                    run.events.append((time.monotonic(), event))
                continue
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if not isinstance(event, dict):
                continue
            run.events.append((time.monotonic(), event))
            if "start" in event or "group" in event:
                deadline = min(time.monotonic() + timeout, file_deadline)
        try:
            run.returncode = proc.wait(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:  # closed its stdout but does not exit
            run.timed_out = True
            _kill(proc)
            run.returncode = proc.wait()
        for r in readers:
            r.join(timeout=5)
    finally:
        if proc is not None:
            _kill(proc)
            proc.wait()
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()
        shutil.rmtree(workdir, ignore_errors=True)
    return run


def behaviour_checks(fmu: Path, model: Model, plan: dict, timeout: float,
                     file_timeout: float) -> Tuple[List[dict], dict]:
    """The checks of the child processes, in the order of BEHAVIOUR_CHECKS, and what the
    derived checks need (``returned`` of the probes, logger problems, messages logged)."""
    results: Dict[str, dict] = {}
    evidence = {"returned": {}, "logger": [], "logged": 0, "tool_errors": []}
    file_deadline = time.monotonic() + file_timeout
    once = (model.cs or {}).get("canBeInstantiatedOnlyOncePerProcess") in ("true", "1")
    pending = list(GROUPS)
    if once:  # one instance per process: every group in a process of its own
        for g in MULTI_INSTANCE_GROUPS:
            for c in GROUPS[g]:
                results[c] = check_result("fmu", c, "skip", "not run: the FMU declares "
                                                            "canBeInstantiatedOnlyOncePerProcess")
        pending = [g for g in pending if g not in MULTI_INSTANCE_GROUPS]
    while pending:
        batch = pending[:1] if once else pending
        run = _run_child(fmu, batch, plan, timeout, file_deadline)
        started, finished = [], set()
        current = doing = None
        began = time.monotonic()
        fatal = done = False
        for t, ev in run.events:
            if "group" in ev:
                started.append(ev["group"])
            elif "start" in ev:
                current, doing, began = ev["start"], None, t
            elif "doing" in ev:
                doing = ev["doing"]
            elif "result" in ev:
                name = ev["result"]
                results[name] = check_result("fmu", name, ev.get("status", "fail"),
                                             ev.get("message", ""),
                                             t - began if current == name else 0.0)
                if "returned" in ev:
                    evidence["returned"][name] = ev["returned"]
                current = doing = None
            elif "logger" in ev:
                evidence["logger"].append(ev["logger"])
            elif "tool_error" in ev:
                evidence["tool_errors"].append(ev["tool_error"])
            elif "logged" in ev:
                evidence["logged"] += int(ev["logged"])
            elif "group_done" in ev:
                finished.add(ev["group_done"])
            elif "fatal" in ev:
                fatal = True
            elif "done" in ev:
                done = True
        gate = next((c for c in ("exported functions", "version and platform", "instantiate")
                     if results.get(c, {}).get("status") == "fail"), None)
        if done or fatal:
            pending = [g for g in pending if g not in (batch if done else started)]
            if gate and pending:  # no library, no instance: nothing else can run
                for g in pending:
                    for c in GROUPS[g]:
                        results.setdefault(c, check_result("fmu", c, "skip",
                                                           f"not run: {gate!r} failed"))
                break
            continue

        # the process died or hung: say so on the check that was running
        broken = [g for g in started if g not in finished]
        not_started = [g for g in batch if g not in started]
        group = broken[-1] if broken else (not_started[0] if not_started else None)
        if group is None:  # every group had finished: it died on the way out
            pending = [g for g in pending if g not in batch]
            continue
        where = current or (group if broken else
                            f"the start of {group}" if started else "start-up")
        if run.file_timed_out:
            cause = f"the file's time limit of {file_timeout:g} s ran out during {where}"
        elif run.timed_out:
            cause = f"did not finish within {timeout:g} s during {where}"
        elif run.returncode is not None and run.returncode < 0:
            cause = f"crashed the process ({_signal_text(run.returncode)}) during {where}"
        else:
            cause = f"the process exited with code {run.returncode} during {where}"
        if doing:
            cause += f" ({doing})"
        if run.timed_out:
            cause += "; the process was killed"
        if run.stderr_tail:
            cause += f"; its last output: {run.stderr_tail[-1][:300]}"

        victim = current or next((c for c in GROUPS[group] if c not in results), None)
        if victim is not None:
            results[victim] = check_result("fmu", victim, "fail", cause,
                                           time.monotonic() - began if current else 0.0)
        what = "hung" if run.timed_out else "died"
        for c in GROUPS[group]:
            if c not in results:
                results[c] = check_result("fmu", c, "skip", f"not run: the process {what} during "
                                                            f"{where}")
        rest = [g for g in pending if g not in started and g != group]
        if run.timed_out or not started:
            # a hang costs a timeout per group, and a child that dies before its first
            # group would die again: stop here
            for g in rest:
                for c in GROUPS[g]:
                    results.setdefault(c, check_result("fmu", c, "skip",
                                                       f"not run: an earlier check {what} "
                                                       f"({where})"))
            break
        pending = rest
    checks = [results.get(c) or check_result("fmu", c, "skip", "not run") for c in BEHAVIOUR_CHECKS]
    return checks, evidence


def derived_checks(checks: List[dict], evidence: dict, out: Checks) -> None:
    """The checks derived from what the children saw, added to ``out``: "fmi2Error, not
    fmi2Fatal" from the statuses the probes returned, "logger" from the logger's problems."""
    by_name = {c["name"]: c for c in checks}
    probes = [c for g in PROBE_GROUPS for c in GROUPS[g]]
    returned = evidence["returned"]
    ran = [p for p in probes if p in returned]
    fatal = [p for p in ran if returned[p] == "fmi2Fatal"]
    if fatal:
        out.add("fmi2Error, not fmi2Fatal", "fail", "fmi2Fatal answered " + "; ".join(
            f"{by_name[p]['message'].split(' returned ')[0]} ({p})" for p in fatal)
            + "; fmi2Fatal gives up every instance of the FMU in the process where fmi2Error "
              "would do")
    elif ran:
        out.add("fmi2Error, not fmi2Fatal", "pass", "no probe answered fmi2Fatal ("
                + ", ".join(f"{p}: {returned[p]}" for p in ran) + ")")
    else:
        out.add("fmi2Error, not fmi2Fatal", "skip", "not run: no probe ran")
    ran_any = any(c["status"] != "skip" for c in checks)
    if evidence["logger"]:
        out.add("logger", "fail", listing(evidence["logger"]))
    elif ran_any:
        n = evidence["logged"]
        out.add("logger", "pass", f"{n} message{'s' if n != 1 else ''} logged, each with the "
                "componentEnvironment and instanceName of its instance and an allowed "
                "category" if n else "the FMU logged no message")
    else:
        out.add("logger", "skip", "not run: the FMU was not run")
