"""``mr-cosim validate PATH...``: a compliance checker for FMI 2.0 co-simulation FMUs and
SSP 1.0 files, ours or anybody's, for CI pipelines.

Every check has a **severity** taken from the standard and a **reference** that quotes the
section it rests on (FMI 2.0.4; for SSP the normative SSP 1.0 schemas):

- ``error``: the standard requires it of the FMU, its archive, its schema or its XML
  rules ("shall", "must");
- ``warning``: robustness the standard does not require (refusing a call that the
  importer was not allowed to make, fmi2Fatal where fmi2Error would do, a parameter among
  the dependencies of an output);
- ``info``: facts (capabilities, platforms, missing units, a run the FMU ended itself);
  an info check never fails a file, not even under ``strict``.

A check's ``status`` is ``pass``, ``fail`` or ``skip``; a file passes when no check of
severity error failed (``strict``: and no warning). `SEVERITIES` lists every check.

For an FMU, first what can be read without loading its binary (the model description
checks cover what the FMU Compliance Checker's XML parser, FMI Library 2.0.3, rejects,
and more), then, in a child process (`cosim.validation.child`), the FMU at work: the
default experiment from ``startTime`` to ``stopTime`` with its ``stepSize`` (1 s and
1 ms where it has none), as the FMU Compliance Checker simulates, plus the state,
reset, instance and probing checks. A crash of the FMU or a hang becomes a failed check;
after a crash the remaining groups run in a new child process.

An SSP (``.ssp`` archive, a folder with ``SystemStructure.ssd``, or an ``.ssd``): the
schemas and semantics of its SSDs and SSVs against its FMUs, then every distinct FMU it
references, listed as a file of its own (``<ssp>!/<path in the SSP>``).

Python::

    from cosim.validation import validate
    report = validate(["fmus/FullVehicle.ssp", "other.fmu"], strict=False)
    report["passed"], report["files"][0]["checks"]

``report`` is what ``--json`` prints: ``{"files": [{"path", "kind": "fmu"|"ssp",
"passed", "errors", "warnings", "checks": [{"name", "status", "severity", "reference",
"message", "seconds"}]}], "passed", "strict", "errors", "warnings", "tool_errors"}``
(``tool_errors``: what the checker itself could not do, such as writing an output CSV;
never an FMU's error, and ``mr-cosim validate`` exits 3 for it).

The modules, one reason to change each:

==================  ======================================================================
``catalogue``       the checks: names, groups, severities and the references they rest on
``records``         a check's result, a file's entry, the checker's own failure
``model``           modelDescription.xml read leniently into plain data
``schemas``         the XML schemas (FMI 2.0.4, SSP 1.0) files are validated against
``rules``           the FMI 2.0.4 rules on names, variables, types, units, ranges and the
                    default experiment
``structure``       the FMI 2.0.4 rules on ModelStructure and derivatives
``static``          an FMU's checks without its binary, in order: archive, schema, the
                    rules, implementation, platforms, capabilities
``experiment``      what the simulation runs: the plan of the child, the input file
``behaviour``       the child processes, parent side: start them, read their protocol,
                    crashes and hangs as failed checks; the derived checks
``ssp_documents``   an SSP read for its checks: SSD and SSV trees, units, components, URIs
``ssp_checks``      the SSP 1.0 checks, one function each
``checker``         `validate`, `check_fmu`, `check_ssp`: which checks each file gets
``reports``         the report as text and JUnit XML, the table of every check
``child``           the child process (``python -m cosim.validation.child``): start and end
``child_protocol``  the JSON lines the child writes to the parent
``child_fmu``       the FMU in the child through fmpy: the plan, instances, the logger
``child_checks``    the behavioural checks, group by group
==================  ======================================================================

The command line (``mr-cosim validate``, ``python -m cosim.validation``) is
`cosim.cli.validate`.
"""
from cosim.errors import UsageError

#: The public names and the module each comes from.
_EXPORTS = {
    **dict.fromkeys(("validate", "check_fmu", "check_ssp", "DEFAULT_TIMEOUT",
                     "DEFAULT_FILE_TIMEOUT"), "checker"),
    **dict.fromkeys(("Experiment", "read_input_file", "DEFAULT_STOP", "DEFAULT_STEP"),
                    "experiment"),
    **dict.fromkeys(("format_file", "format_summary", "write_junit", "junit_xml",
                     "severity_table"), "reports"),
    **dict.fromkeys(("STATIC_CHECKS", "BEHAVIOUR_CHECKS", "DERIVED_CHECKS", "FMU_CHECKS",
                     "SSP_CHECKS", "SEVERITIES"), "catalogue"),
}

__all__ = ["UsageError", *_EXPORTS]


def __getattr__(name: str):
    """A public name, imported when it is first asked for: the child process (``python -m
    cosim.validation.child``) imports this package too, and needs none of them."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
