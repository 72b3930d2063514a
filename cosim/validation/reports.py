"""The report for people and for CI: one file's table (`format_file`), the final line
(`format_summary`), JUnit XML (`junit_xml`, `write_junit`) and the table of every check
(`severity_table`, the one in docs/validate.md). The JSON report is the report itself
(`cosim.validation.validate`'s return value). One reason to change: how a report is shown.
"""
from __future__ import annotations

import collections
from pathlib import Path
from xml.sax.saxutils import escape as _xml_escape, quoteattr as _xml_attr

from cosim.validation.catalogue import FMU_OF_SSP, SEVERITIES


_RESULT = {("pass", "error"): "pass", ("pass", "warning"): "pass", ("pass", "info"): "info",
           ("fail", "error"): "ERROR", ("fail", "warning"): "WARNING", ("fail", "info"): "info",
           ("skip", "error"): "skip", ("skip", "warning"): "skip", ("skip", "info"): "skip"}


def summary(entry: dict) -> str:
    """One file's counts: passed, errors and warnings (with their names), skipped."""
    checks = entry["checks"]
    counts = collections.Counter(c["status"] for c in checks)
    errors = [c["name"] for c in checks if c["status"] == "fail" and c["severity"] == "error"]
    warnings = [c["name"] for c in checks
                if c["status"] == "fail" and c["severity"] == "warning"]
    parts = [f"{counts['pass']} passed", f"{len(errors)} error{'s' if len(errors) != 1 else ''}"
             + (f" ({', '.join(errors)})" if errors else ""),
             f"{len(warnings)} warning{'s' if len(warnings) != 1 else ''}"
             + (f" ({', '.join(warnings)})" if warnings else ""),
             f"{counts['skip']} skipped"]
    return ", ".join(parts)


def format_file(entry: dict) -> str:
    """One file's table: check, result (pass, ERROR, WARNING, info, skip), message; a failed
    check's reference on the line after its message."""
    width = max([len(c["name"]) for c in entry["checks"]] + [5])
    lines = [f"{entry['path']} ({entry['kind'].upper()})",
             f"  {'check':<{width}}  {'result':<7}  message"]
    for c in entry["checks"]:
        result = _RESULT[(c["status"], c["severity"])]
        message = (c["message"] or "").splitlines() or [""]
        lines.append(f"  {c['name']:<{width}}  {result:<7}  {message[0]}")
        lines += [f"  {'':<{width}}  {'':<7}    {m}" for m in message[1:]]
        if c["status"] == "fail" and c["severity"] != "info":
            lines.append(f"  {'':<{width}}  {'':<7}    reference: {c['reference']}")
    lines.append(f"  -> {'passed' if entry['passed'] else 'FAILED'}: {summary(entry)}")
    return "\n".join(lines)


def format_summary(report: dict) -> str:
    """The final line: ``validate: passed: ...`` or ``validate: FAILED: ...``."""
    files = report["files"]
    failed = [f["path"] for f in files if not f["passed"]]
    n = len(files)
    e, w = report["errors"], report["warnings"]
    counts = f"{e} error{'s' if e != 1 else ''}, {w} warning{'s' if w != 1 else ''}"
    mode = "--strict: warnings fail" if report.get("strict") else ""
    if not failed:
        return f"validate: passed: {n} file{'s' if n != 1 else ''}, {counts}" + (
            f" ({mode})" if mode else "")
    return (f"validate: FAILED: {len(failed)} of {n} file{'s' if n != 1 else ''} failed "
            f"({counts}{'; ' + mode if mode else ''}): {', '.join(failed)}")


def junit_xml(report: dict) -> str:
    """The report as JUnit XML: one testsuite per file, one testcase per check; a failure
    for a failed error (and, under ``strict``, a failed warning), skipped for a skipped
    check; the message, severity and reference in each testcase's system-out."""
    strict = report.get("strict", False)
    suites = []
    tot = collections.Counter()
    for f in report["files"]:
        cases = []
        n_fail = n_skip = 0
        seconds = 0.0
        for c in f["checks"]:
            seconds += c.get("seconds", 0.0)
            failing = c["status"] == "fail" and (c["severity"] == "error"
                                                 or (strict and c["severity"] == "warning"))
            body = []
            first = (c["message"] or "").splitlines()[0] if c["message"] else ""
            if failing:
                n_fail += 1
                detail = f"{c['message']}\nreference: {c['reference']}"
                body.append(f"      <failure type={_xml_attr(c['severity'])} "
                            f"message={_xml_attr(first)}>{_xml_escape(detail)}</failure>")
            elif c["status"] == "skip":
                n_skip += 1
                body.append(f"      <skipped message={_xml_attr(first)}/>")
            verdict = _RESULT[(c["status"], c["severity"])]
            text = (f"{verdict} ({c['severity']} check): {c['message']}\n"
                    f"reference: {c['reference']}")
            body.append(f"      <system-out>{_xml_escape(text)}</system-out>")
            cases.append(f"    <testcase classname={_xml_attr(f['path'])} "
                         f"name={_xml_attr(c['name'])} time=\"{c.get('seconds', 0.0):.3f}\">\n"
                         + "\n".join(body) + "\n    </testcase>")
        n = len(f["checks"])
        tot.update(tests=n, failures=n_fail, skipped=n_skip)
        suites.append(f"  <testsuite name={_xml_attr(f['path'])} tests=\"{n}\" "
                      f"failures=\"{n_fail}\" errors=\"0\" skipped=\"{n_skip}\" "
                      f"time=\"{seconds:.3f}\">\n"
                      f"    <properties>\n"
                      f"      <property name=\"kind\" value={_xml_attr(f['kind'])}/>\n"
                      f"      <property name=\"errors\" value=\"{f['errors']}\"/>\n"
                      f"      <property name=\"warnings\" value=\"{f['warnings']}\"/>\n"
                      f"    </properties>\n" + "\n".join(cases) + "\n  </testsuite>")
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            f"<testsuites name=\"mr-cosim validate\" tests=\"{tot['tests']}\" "
            f"failures=\"{tot['failures']}\" errors=\"0\" skipped=\"{tot['skipped']}\">\n"
            + "\n".join(suites) + "\n</testsuites>\n")


def write_junit(report: dict, path) -> Path:
    """`junit_xml` of ``report`` written to ``path``; returns the path."""
    path = Path(path)
    path.write_text(junit_xml(report), encoding="utf-8")
    return path


def severity_table() -> str:
    """The Markdown table of every check: kind, check, severity, reference (the README's)."""
    rows = ["| file | check | severity | reference |", "|---|---|---|---|"]
    for kind, checks in (("FMU", SEVERITIES["fmu"]), ("SSP", SEVERITIES["ssp"])):
        for name, (severity, reference) in checks.items():
            rows.append(f"| {kind} | {name} | {severity} | {reference.replace('|', '/')} |")
    rows.append(f"| SSP | FMU *path* | {FMU_OF_SSP[0]} | {FMU_OF_SSP[1]} |")
    return "\n".join(rows)
