"""``mr-cosim``, the command line: one module per command, each with its ``add_parser`` and
the function that turns the parsed arguments into a call of the layers below; nothing
outside this package (but ``__main__`` modules) imports it. The console script is
`cosim.cli.main.console`.

===================  =====================================================================
``main``             assembles the commands' ``add_parser``; signals from the first
                     instant; the exit codes
``common``           what the commands share: the default folders, ``--system``, ``--set``,
                     ``--replace``
``__main__``         ``python -m cosim.cli``
``run``              ``mr-cosim run``: one run of an SSP system, the car or any other
``plot``             ``mr-cosim plot`` (over `cosim.figures.signals`)
``compare``          ``mr-cosim compare``
``inverse``          ``mr-cosim inverse``
``modes``            ``mr-cosim modes``
``damper_loops``     ``mr-cosim damper-loops``
``identify_damper``  ``mr-cosim identify-damper``
``sweep``            ``mr-cosim sweep``: its options and messages
``bench``            ``mr-cosim bench``
``twins``            ``mr-cosim twins``
``docs``             ``mr-cosim docs`` and ``mr-cosim variables``
``build``            ``mr-cosim build``: the FMUs, the native twins and the SSP systems
``export``           ``mr-cosim export-system``: the car as one container FMU
``validate``         ``mr-cosim validate``: its options, output and exit codes
===================  =====================================================================
"""
