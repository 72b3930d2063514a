"""RoadPlayback: a road profile played back as an FMI 2.0 co-simulation slave (pythonfmu).

The FMU carries the profile as ``resources/road.csv`` (the format of
``cosim.car.road.RoadProfile.to_csv``) and outputs the four road displacements ``road_FL`` ..
``road_RR`` at the current communication point: after ``fmi2DoStep(t, h)`` the outputs are
the profile at ``t + h``, after initialisation the profile at the start time. A master
holds them over the next step (zero-order hold), which is what the project's own master
does with a road it feeds to the system inputs. Standard library only.
"""
