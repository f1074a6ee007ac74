"""gearfmu: geared rotor-bearing models on oil journal bearings, as FMI co-simulation components.

Physics after Theodossiades & Natsiavas, J. Sound Vib. 243(4) (2001) 721-745.
"""
__version__ = "0.1.0"
