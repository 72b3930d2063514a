"""The figures: matplotlib's object API only (no pyplot state, no display), drawn from the
data they are given; a figure module imports no study (`cosim.studies`) and no command
(`cosim.cli`). Import the figure's own module; the package exports nothing of its own.

================  ========================================================================
``style``         what the figures share: styles per controller and the Okabe-Ito
                  palette, units typeset, envelopes at screen resolution, titles, saving
                  as PNG, SVG or PDF, the check that no two texts overlap or are clipped
                  (in each format), the figure options of the commands
``run``           the figure of one run of the car (``mr-cosim run``'s ``signals.png``)
``signals``       the recorded signals of runs and cross-check CSVs, one per panel, runs
                  overlaid, with the FMUs' descriptions and units (``mr-cosim plot``;
                  ``from cosim import plot``)
``compare``       the paper's figures redrawn from a compare result
``damper_loops``  the paper's Fig. 3: the damper's loops under harmonic excitation, sampled
                  from the damper's physics, drawn and written with their CSV
``inverse``       the inverse study's figures, from its JSON document
``sweep``         the summary plots of a sweep and of its alpha study
================  ========================================================================
"""
