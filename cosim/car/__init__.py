"""The car: the paper's full vehicle as one layer on the domain-free engine (`cosim.engine`).

It knows what makes a system of FMUs the car (its corners, components, order and
records), the road that excites it, the figures a run is judged by, the car's SSP files and
the monolithic reference that checks the co-simulation. It imports the engine and the
FMUs' physics (`vehicle_fmu`, `damper_fmu`, `controller_fmu`), nothing above it. The
public face of the package is `cosim` itself; here every name is imported from its module.

The modules, one reason to change each:

===================  ===================================================================
``constants``        what the car is made of: corners, components, the Gauss-Seidel
                     order, the default record and system, the sweep's names of the car's
                     parameters
``experiment``       the car on the engine: `run` and `run_on`, the road as the system's
                     inputs, the metrics and comfort figures as observers of the run
``road_spectra``     the law of the random road: ISO 8608 classes, the eq. (10) spectra,
                     the coherence of an isotropic surface
``road``             making roads: the eq. (10) tracks, `generate_road`, `RoadProfile`, and
                     `RoadSpec` (the road of a run, one step longer than the run)
``road_csv``         measured road profiles from CSV
``metrics``          the paper's metrics (Sec. V), computed while a run goes
``comfort``          ride comfort after ISO 2631-1 (weightings, weighted RMS, VDV, MTVV)
``system``           the car's system as data and its SSP files (scenarios, the road
                     system, the native systems)
``reference``        the monolithic reference run: `simulate_reference`, what it records
``reference_setup``  the reference's parameters: a scenario resolved into the physics
                     dataclasses
``reference_model``  the reference's continuous part: eq. (11) on arrays, the modes and
                     events of the corners around solve_ivp, the road in pieces
===================  ===================================================================
"""
