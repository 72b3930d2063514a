"""Runs of the car: one run spec in, one record out, and many of them in process or on
dask.distributed, below the studies that use them (`cosim.studies`: compare, bench,
sweep). It imports the car (`cosim.car`) and the engine, nothing above it. Every name is
imported from its module.

The modules, one reason to change each:

==========  ==========================================================================
``spec``    run specs: fields, defaults, aliases, keys; the grammar of values and seeds,
            TOML, grid and random expansion, the check against the system
``tasks``   the worker task: one run spec in, its record out; the systems a process keeps
            loaded between runs
``cluster`` the dask LocalCluster or a scheduler address; worker count; signals
``cache``   one JSON record per run, written atomically, checked when read
``batch``   the one batch runner of many runs (in process or on dask): jobs, the
            sliding window, the cache, interrupts
==========  ==========================================================================
"""
