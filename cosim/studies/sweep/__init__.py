"""The sweep study (``mr-cosim sweep``): many co-simulations on dask.distributed, from a laptop to a cluster.

A *run* is fully defined by a small dict of parameters, a *run spec* (`cosim.runs.spec`)::

    {"scenario": "combined", "seed": 3, "road_class": "D", "speed_kmh": 40.0,
     "duration": 20.0, "step": 0.001, "road_mode": "delayed", "algorithm": "gauss-seidel",
     "controller.alpha": 0.6, "damper.c_0": 900.0}

A sweep is a list of run specs (`expand`: a grid, or random draws of ranges crossed with
lists). `run_sweep` runs the ones without a record in ``DIR/cache`` through the batch
runner (`cosim.runs.batch`, which ``mr-cosim compare`` and ``bench`` share) and writes
``DIR/results.csv`` (and ``results.parquet`` where pyarrow is installed), one row per
run, the summary plots and, when ``controller.alpha`` is swept over at least three
values, ``DIR/alpha_report.md``.

The modules of this package, one reason to change each:

==================  ======================================================================
``runner``          the sweep: cache look-up, the batch, the table, plots, the report;
                    resumable and interrupt-safe
``output``          ``results.csv`` and ``results.parquet``
``stats``           the alpha study's optimum and its bootstrap interval
``report``          the Markdown alpha report
==================  ======================================================================

What a sweep runs on lives below it, in `cosim.runs` (shared with ``mr-cosim compare``,
``inverse`` and ``bench``): the run specs (`cosim.runs.spec`: fields, defaults, aliases,
keys; the grammar of values and seeds, TOML, grid and random expansion, the check against
the system), the cache (`cosim.runs.cache`: one JSON record per run, written atomically,
checked when read), the worker task (`cosim.runs.tasks`: one run spec in, its record out)
and the cluster (`cosim.runs.cluster`: the dask LocalCluster or a scheduler address; worker
count; signals). The figures of a sweep are `cosim.figures.sweep`, the command
``mr-cosim sweep`` is `cosim.cli.sweep`.

The public API (exported here)
------------------------------
run specs: `RUN_FIELDS`, `DEFAULTS`, `ALIASES`, `ALPHA_STUDY`, `Dimension`,
`parse_values`, `parse_seeds`, `load_config`, `expand`, `normalise_spec`,
`fmu_parameters`, `canonical`, `run_key`, `swept_names`, `validate`;
the cache: `Cache`, `record_problem`; one run: `run_one`; the cluster: `open_client`,
`check_workers`, `default_workers`, `max_workers`; the sweep: `run_sweep`, `SweepResult`;
the table: `result_columns`, `write_table`, `read_table`; the alpha study: `alpha_study`,
`write_alpha_report` (the run specs, the cache, one run and the cluster re-exported from
`cosim.runs`). The plots are drawn by `cosim.figures.sweep` (matplotlib, imported when
drawn); the throughput benchmark is `cosim.studies.bench.throughput`.

Python API::

    from cosim.studies.sweep import expand, run_sweep
    runs = expand({"scenario": ["passive", "combined"], "seed": [1, 2, 3, 4],
                   "duration": 20.0})
    result = run_sweep(runs, "fmus/FullVehicle.ssp", "results/sweep", workers=2)
    result.rows[0]["body_acc_rms"], result.paths["csv"]
"""
from cosim.runs.spec import (ALIASES, ALPHA_STUDY, DEFAULTS, RUN_FIELDS, Dimension, canonical,
                              expand, fmu_parameters, load_config, normalise_spec, parse_seeds,
                              parse_values, run_key, swept_names, validate)
from cosim.runs.cache import Cache, record_problem
from cosim.runs.cluster import check_workers, default_workers, max_workers, open_client
from cosim.runs.tasks import run_one
from cosim.studies.sweep.output import read_table, result_columns, write_table
from cosim.studies.sweep.stats import alpha_study
from cosim.studies.sweep.report import write_alpha_report
from cosim.studies.sweep.runner import SweepResult, run_sweep

__all__ = [
    "RUN_FIELDS", "DEFAULTS", "ALIASES", "ALPHA_STUDY", "Dimension", "parse_values",
    "parse_seeds", "load_config", "expand", "normalise_spec", "fmu_parameters", "canonical",
    "run_key", "swept_names", "validate", "Cache", "record_problem", "run_one",
    "open_client", "check_workers", "default_workers", "max_workers", "SweepResult",
    "run_sweep", "result_columns", "write_table", "read_table", "alpha_study",
    "write_alpha_report",
]
