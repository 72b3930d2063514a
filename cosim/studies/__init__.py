"""The studies: what the project computes from many runs of the car, each to reproduce or
question a claim of the paper, and the generated blocks of the documentation that show them.

Each study keeps its computing, its reporting and its command line apart: the figures it
draws are in `cosim.figures`, its command in `cosim.cli`; a study imports the layers below
it (`cosim.runs`, `cosim.car`, `cosim.engine`) and `cosim.figures`, never `cosim.cli`. Import
the study's own module; the package exports nothing of its own.

========================  ================================================================
``compare``               the paper's evaluation: the runs over seeds and their statistics,
                          the evidence variants, the convergence study against the
                          monolithic reference
``compare_report``        compare's Markdown tables, ``report.md`` and ``compare.json``
``inverse``               the inverse study: targets, grid, runs, judgement, findings
``inverse_report``        the inverse study's report and its strict JSON
``sweep/``                many runs on dask, the results table and the alpha study (its
                          ``__init__`` has its own table)
``twins``                 the evidence that the native twins compute what the Python ones do
``bench``                 the speed and memory figures of the master, measured
``bench_report``          bench's figures as Markdown, each beside its target
``damper_identification`` the covariance analysis of the passive car and the damper
                          coefficients identified from it
``damper_loops``          the energy the damper dissipates per cycle of Fig. 3's loops
``docs_blocks``           the generated blocks of README.md and docs/*.md: what each is made
                          from, finding, checking and rewriting them
========================  ================================================================
"""
