"""The engine: a fixed-step FMI 2.0 co-simulation master for any system an SSP describes.

It knows no domain (no vehicle, no road): it imports nothing of the package but
`cosim.errors` and its own modules, and reaches the FMUs only through their ``.fmu`` files
and fmpy. One run: `execution` reads the system (`ssp`), binds it, loads the FMUs (`fmu`),
initialises and steps them (`algorithm`, or `core` in C), with `observers` watching and
`inputs` feeding the system's own inputs, and gives back a `results.RunResult`.

The modules, one reason to change each:

================  ====================================================================
``execution``     how one run goes: Execution in its phases (read, bind, load,
                  initialise, step, collect), simulate, run_guarded
``ssp``           the system as data, read from SSP files and checked before any FMU
                  loads (a package: model, read, check, replace)
``names``         ``component.variable`` names and the one "did you mean"
``scenarios``     which parameter values a run sets: a parameter set, overrides on top
``params``        the one check of a value for an FMU variable
``connections``   what a connection does to its value (types, units,
                  LinearTransformation, held values), the order from feedthrough
``algorithm``     how the system is stepped: routes, Gauss-Seidel and Jacobi, the Python
                  loop, run_steps
``core``          the bridge to the C loop (the extension ``_mrsc_stepcore``,
                  built from ``_stepcore.c``)
``fmu``           how the master talks to an FMU: FmuSlave over fmpy, the FMI callbacks
                  and their one logger, the FMI call log, instantiation
``observers``     what is watched and kept of a run: the Observer protocols, the CSV and
                  memory recorders, envelopes, progress
``inputs``        how a run's inputs are read and given: input files, numeric CSV,
                  InputSource, TableInputs
``results``       what a run reports: RunSettings, RunResult, strict JSON, summary.json,
                  the result file a user names (CSV, the MAT-file of Modelica tools)
``limits``        the memory and disk a run's rows may take
``lifecycle``     how work starts and stops: signals, temporary and output folders, OS
                  errors
``archive``       unpacking SSP and FMU archives safely, within limits
================  ====================================================================

The errors are in `cosim.errors`. The package's public face is `cosim` itself; here each
module is imported by name (``from cosim.engine.execution import simulate``), so that a
tool that needs one module (the validator's child, a build) loads no more.
"""
