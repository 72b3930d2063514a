"""The catalogue of the checks: every check's name, its group, its severity and the reference
it rests on (FMI 2.0.4; for SSP the normative SSP 1.0 schemas). One reason to change: a check
is added, renamed or its severity or reference changes.

The parent and the child process both read it: the child reports the behavioural checks of
each group in `GROUPS`, the parent knows them from here.
"""
from __future__ import annotations

from typing import Dict, Tuple


_STATIC: Dict[str, Tuple[str, str]] = {
    "archive": (
        "error", "FMI 2.0.4 §2.3: a ZIP file with extension \".fmu\" holding "
        "modelDescription.xml; compression 0 (store) or 8 (deflate), no encryption, "
        "\"version needed to extract\" at most 2.0, no links, \"/\" as path separator"),
    "schema": (
        "error", "FMI 2.0.4 §2.2: modelDescription.xml is defined by the schema "
        "fmi2ModelDescription.xsd (validated with the 2.0.4 schema files that fmpy ships)"),
    "co-simulation interface": (
        "error", "FMI 2.0.4 §2.2.1: fmiVersion=\"2.0\"; §4.3.1: a co-simulation FMU has a "
        "CoSimulation element"),
    "model identifier": (
        "error", "FMI 2.0.4 §4.3.1: modelIdentifier is a \"short class name according to C "
        "syntax\", also the name of the shared library (§2.1.1)"),
    "variable names": (
        "error", "FMI 2.0.4 §2.2.7: name is \"the full, unique name of the variable\"; "
        "§2.2.9: \"The names must be unique, non-empty strings\", flat names without CR, LF, "
        "TAB, structured names in the EBNF of §2.2.9"),
    "causality and variability": (
        "error", "FMI 2.0.4 §2.2.7: the allowed combinations of causality, variability and "
        "initial (the tables of §2.2.7); only Real can be \"continuous\"; at most one "
        "\"independent\" variable, of type Real; canHandleMultipleSetPerTimeInstant and "
        "reinit must not be present in a co-simulation-only FMU"),
    "start values": (
        "error", "FMI 2.0.4 §2.2.7: \"If initial = exact or approx, or causality = input, a "
        "start value must be provided. If initial = calculated, or causality = independent, "
        "it is not allowed to provide a start value\""),
    "value references": (
        "error", "FMI 2.0.4 §2.2.7 (alias variables): two variables that can both be set "
        "cannot be aliases; at most one variable of an alias set with variability != "
        "constant can have a start attribute; constants are aliases of constants only, with "
        "identical start values; all variables of a set have the same unit"),
    "types": (
        "error", "FMI 2.0.4 §2.2.3: SimpleType names unique and different from all variable "
        "names; Enumeration item values unique; §2.2.7: declaredType names a SimpleType of "
        "the same base type, required for Enumeration"),
    "units": (
        "error", "FMI 2.0.4 §2.2.2: Unit and DisplayUnit names unique; §2.2.3: a unit must be "
        "defined under UnitDefinitions; \"It is an error if displayUnit is defined ... but "
        "unit is not, or unit is not defined under <UnitDefinitions><Unit>\""),
    "display units": (
        "warning", "FMI 2.0.4 §2.2.3: a displayUnit not defined under its Unit \"is "
        "ignored\" (the FMU Compliance Checker rejects the XML); §2.2.2: a conversion factor "
        "of 0 converts nothing (FMI Library rejects it)"),
    "missing units": (
        "info", "FMI 2.0.4 §2.2.2, §2.2.3: units are optional (the unit attribute and the "
        "UnitDefinitions element may be left out); without them an importer can neither "
        "check nor convert connections"),
    "ranges": (
        "error", "FMI 2.0.4 §2.2.3: min and max bound every value of the variable (value >= "
        "min, value <= max), the start value included (§2.2.7); the value of an Enumeration "
        "is one of its Items"),
    "derivatives": (
        "error", "FMI 2.0.4 §2.2.7: derivative is the index of another Real variable (1 to "
        "the number of variables); §2.2.8: every variable listed under Derivatives has "
        "derivative; a continuous-time state has causality local or output"),
    "model structure": (
        "error", "FMI 2.0.4 §2.2.8: Unknown indices between 1 and the number of variables; "
        "Outputs lists every output once; dependencies are Knowns (or parameters, see "
        "\"dependencies on parameters\"), in ascending order; dependenciesKind only with "
        "dependencies and as many entries, in InitialUnknowns only \"dependent\" or "
        "\"constant\""),
    "dependencies on parameters": (
        "info", "FMI 2.0.4 §2.2.8 (fmi2VariableDependency.xsd), Outputs and Derivatives: "
        "\"Dependency of scalar Unknown from Knowns in Continuous-Time and Event Mode "
        "(ModelExchange), and at Communication Points (CoSimulation) ... The Knowns are "
        "\"inputs\", \"continuous states\" and \"independent variable\"\"; a parameter is "
        "none of them, but it is constant while the FMU steps, so the list is wider than "
        "the standard defines and misleads no importer (the Reference FMUs' BouncingBall "
        "lists its parameter g); InitialUnknowns: \"The Knowns are \"inputs\", \"variables "
        "with initial=exact\", and \"independent variable\"\", so a parameter with "
        "initial=exact is a Known there and passes"),
    "initial unknowns": (
        "error", "FMI 2.0.4 §2.2.8: InitialUnknowns lists initial unknowns only (outputs and "
        "continuous-time states or derivatives with initial approx or calculated, "
        "calculatedParameters); \"The resulting list is not allowed to have duplicates\"; "
        "\"The Unknowns in this list must be ordered according to their ScalarVariable "
        "index\""),
    "initial unknowns complete": (
        "warning", "FMI 2.0.4 §2.2.8: the list \"consists of all variables with (1) causality "
        "= output and (initial = approx or calculated), (2) causality = calculatedParameter "
        "and (3) all continuous-time states and all state derivatives ... with initial = "
        "approx or calculated\" (a description, no \"must\"; the schema makes the element "
        "optional); outputs stay readable in Initialization Mode (§4.2.4), but the importer "
        "does not learn their dependencies"),
    "default experiment": (
        "warning", "FMI 2.0.4 §2.2.5: DefaultExperiment gives \"meaningful\" defaults; "
        "stopTime after startTime, stepSize and tolerance > 0"),
    "implementation": (
        "error", "FMI 2.0.4 §2.3: \"The FMU must be distributed with at least one "
        "implementation\": sources/ or binaries/<platform>/<modelIdentifier>.<dll|so|dylib>"),
    "platforms": (
        "info", "FMI 2.0.4 §2.3: the binaries/ folders and sources/ in the FMU"),
    "container platforms": (
        "error", "FMI 2.0.4 §2.3: binaries/<platform> holds the FMU's implementation for that "
        "platform; a container FMU (fmpy's, resources/container.json) implements a platform "
        "only if every FMU it holds has a binary for it"),
    "capabilities": (
        "info", "FMI 2.0.4 §4.3.1: the capability flags of CoSimulation"),
    "binary for this platform": (
        "warning", "FMI 2.0.4 §2.3: binaries are optional per platform; without one for this "
        "machine the FMU is not run here"),
}

#: Section numbers and rules of the FMI 2.0.4 standard that the behavioural checks rest on.
#: ``name: (severity, reference)``; severity "error": the standard requires the behaviour
#: of the FMU; "warning": robustness it does not require.
_BEHAVIOUR: Dict[str, Tuple[str, str]] = {
    "exported functions": (
        "error", "FMI 2.0.4 §2.3: \"it is required that all functions specified for ... "
        "Co-Simulation are present, even if they are only needed for capabilities that the "
        "FMU does not support\" (the list of fmi2Functions.h)"),
    "version and platform": (
        "error", "FMI 2.0.4 §2.1.4: fmi2GetVersion returns fmi2Version (\"2.0\"), "
        "fmi2GetTypesPlatform returns fmi2TypesPlatform (\"default\" for the standard "
        "header)"),
    "instantiate": (
        "error", "FMI 2.0.4 §2.1.5: fmi2Instantiate returns a new instance (NULL only if "
        "instantiation failed)"),
    "setupExperiment": (
        "error", "FMI 2.0.4 §2.1.6, §4.2.4: fmi2SetupExperiment is allowed in state "
        "instantiated, and the FMU must support the calling sequences of the state "
        "machine"),
    "initialisation": (
        "error", "FMI 2.0.4 §2.1.6, §4.2.4: fmi2EnterInitializationMode, inputs set in "
        "Initialization Mode, fmi2ExitInitializationMode"),
    "outputs": (
        "error", "FMI 2.0.4 §4.2.4: variables with causality \"output\" can be retrieved "
        "with fmi2GetXXX in Initialization Mode and after it"),
    "simulation": (
        "error", "FMI 2.0.4 §4.2.2: fmi2DoStep integrates exactly to tc_i + hc_i; §2.2.5: "
        "the DefaultExperiment gives startTime, stopTime and the preferred "
        "communication step size"),
    "self-termination": (
        "info", "FMI 2.0.4 §4.2.3: fmi2Terminated \"Returns fmi2True, if the slave wants to "
        "terminate the simulation. Can be called after fmi2DoStep(..) returned fmi2Discard. "
        "Use fmi2LastSuccessfulTime to determine the time instant at which the slave "
        "terminated\": a run the FMU ends so passes, at that time; any other fmi2Discard "
        "fails the check it happened in"),
    "output values": (
        "warning", "FMI 2.0.4 §2.2.3 (non-normative): the FMU is expected to return values "
        "within min/max; the standard does not forbid NaN or infinity"),
    "terminate": (
        "error", "FMI 2.0.4 §2.1.6: fmi2Terminate informs the FMU that the simulation run "
        "is terminated (allowed after a completed step, §4.2.4)"),
    "reset": (
        "error", "FMI 2.0.4 §2.1.6: after fmi2Reset \"the FMU goes into the same state as if "
        "fmi2Instantiate would have been called\""),
    "free": (
        "error", "FMI 2.0.4 §2.1.5: fmi2FreeInstance disposes of the instance"),
    "FMU state": (
        "error", "FMI 2.0.4 §2.1.8: if canGetAndSetFMUstate, fmi2GetFMUstate makes a copy of "
        "the internal FMU state and fmi2SetFMUstate copies it back"),
    "serialized FMU state": (
        "error", "FMI 2.0.4 §2.1.8: if canSerializeFMUstate, a state serialized with "
        "fmi2SerializeFMUstate and deserialized with fmi2DeSerializeFMUstate is the same "
        "state"),
    "two instances": (
        "error", "FMI 2.0.4 §2.1.5: \"An FMU can be instantiated many times (provided "
        "capability flag canBeInstantiatedOnlyOncePerProcess = false)\"; instances are "
        "independent (§2.1.3: \"other FMU instances are not affected\")"),
    "determinism": (
        "warning", "not required by FMI 2.0.4: two runs with the same inputs give the same "
        "outputs (a reproducible FMU)"),
    "doStep before initialisation": (
        "warning", "FMI 2.0.4 §4.2.4: the state machine allows fmi2DoStep only after "
        "fmi2ExitInitializationMode; calling it earlier is forbidden to the importer "
        "(§3.2.3: the behaviour is undefined); the FMU is not required to refuse it"),
    "doStep after terminate": (
        "warning", "FMI 2.0.4 §4.2.4: fmi2DoStep is not allowed in state terminated; "
        "forbidden to the importer, not required of the FMU to refuse"),
    "negative step size": (
        "warning", "FMI 2.0.4 §4.2.2: the communication step size \"must be > 0.0\": a rule "
        "for the master; the FMU is not required to refuse a negative one"),
    "unknown value reference": (
        "error", "FMI 2.0.4 §2.1.2: a function called with a wrong fmi2ValueReference \"has "
        "to return with an error (fmi2Status = fmi2Error)\""),
}

#: The checks each group reports, in order; the parent knows them from here.
GROUPS: Dict[str, Tuple[str, ...]] = {
    "lifecycle": ("exported functions", "version and platform", "instantiate",
                  "setupExperiment", "initialisation", "outputs", "simulation",
                  "self-termination", "output values", "terminate", "reset", "free"),
    "FMU state": ("FMU state", "serialized FMU state"),
    "two instances": ("two instances",),
    "determinism": ("determinism",),
    "doStep before initialisation": ("doStep before initialisation",),
    "doStep after terminate": ("doStep after terminate",),
    "negative step size": ("negative step size",),
    "unknown value reference": ("unknown value reference",),
}

assert set(_BEHAVIOUR) == {c for checks in GROUPS.values() for c in checks}

#: Groups that need two instances in one process.
MULTI_INSTANCE_GROUPS = ("two instances", "determinism")

#: Groups whose single check probes a call the importer may not make.
PROBE_GROUPS = ("doStep before initialisation", "doStep after terminate",
                "negative step size", "unknown value reference")

_DERIVED: Dict[str, Tuple[str, str]] = {
    "fmi2Error, not fmi2Fatal": (
        "warning", "FMI 2.0.4 §2.1.3: fmi2Fatal means \"the model computations are "
        "irreparably corrupted for all FMU instances\" and no function may be called again; "
        "a refused call needs only fmi2Error, after which \"other FMU instances are not "
        "affected\""),
    "logger": (
        "error", "FMI 2.0.4 §2.1.5: the logger gets the componentEnvironment given to "
        "fmi2Instantiate and the instanceName of the instance; categories are those of "
        "LogCategories (NULL if there are none); §2.1.2: an fmi2String input the FMU uses "
        "later must be copied"),
}

_SSP: Dict[str, Tuple[str, str]] = {
    "archive": (
        "error", "SSP 1.0: an .ssp is a ZIP archive with SystemStructure.ssd at its root"),
    "SSD schema": (
        "error", "SSP 1.0 SystemStructureDescription.xsd (normative; the copy fmpy ships): "
        "every .ssd of the SSP"),
    "SSV schema": (
        "error", "SSP 1.0 SystemStructureParameterValues.xsd: every .ssv the SSDs bind and "
        "every .ssv under resources/"),
    "components": (
        "error", "SSP 1.0 SystemStructureDescription.xsd: an element name \"shall be unique "
        "within the directly enclosing system\"; source is a URI relative to the SSD "
        "(\"mandatory\" inside an SSP); an implementation that is requested must be present "
        "in the FMU"),
    "connectors": (
        "error", "SSP 1.0 SystemStructureDescription.xsd, Connectors: \"For components the "
        "set of connectors must match variable/ports of the underlying component "
        "implementation ... by name\"; kind \"must match\" the causality (FMI 2.0); a unit "
        "\"must reference one of the unit definitions provided in the Units element\""),
    "connections": (
        "error", "SSP 1.0 SystemStructureDescription.xsd, Connection: start and end name "
        "connectors of the element or system (declared, since \"those connectors must be "
        "present which are referenced in connections\"); data flows from an output to an "
        "input of the same type and dimension; one connection per input"),
    "parameter bindings": (
        "error", "SSP 1.0 ParameterBinding: the source exists; a parameter name \"must be "
        "unique within the parameter set\", its unit must be defined in the Units of its "
        "file; its type and value must fit the FMU variable (FMI 2.0.4 §2.2.3 min/max, "
        "§2.2.7: only variables with variability != constant and initial exact or approx, "
        "or inputs, can be set)"),
    "unmatched parameters": (
        "warning", "SSP 1.0 ParameterBinding: parameter names with no matching variable \"are "
        "ignored\" (usually a typo)"),
    "unit conversions": (
        "warning", "SSP 1.0 Connection/@suppressUnitConversion, ParameterBinding: values of "
        "one dimension in different units are converted by the importer; many importers "
        "(mr-cosim run among them) do not convert"),
    "unconnected inputs": (
        "info", "FMI 2.0.4 §2.2.7: an input that is not set keeps its start value"),
    "mr-cosim run": (
        "info", "this project's master (cosim.engine.ssp.open_system, check_system): whether "
        "mr-cosim run can run the system"),
}

STATIC_CHECKS = tuple(_STATIC)
BEHAVIOUR_CHECKS = tuple(name for checks in GROUPS.values() for name in checks)
DERIVED_CHECKS = tuple(_DERIVED)
FMU_CHECKS = STATIC_CHECKS + BEHAVIOUR_CHECKS + DERIVED_CHECKS
SSP_CHECKS = tuple(_SSP)

#: ``{"fmu": {check: (severity, reference)}, "ssp": {...}}`` (an SSP also gets one check
#: ``FMU <path>`` per FMU, severity error: the FMU has no error)
SEVERITIES = {"fmu": {**_STATIC, **_BEHAVIOUR, **_DERIVED}, "ssp": dict(_SSP)}
assert len(SEVERITIES["fmu"]) == len(FMU_CHECKS), "check names must be unique"
FMU_OF_SSP = ("error", "the FMU's own checks: no error")
