"""ridepsd: random vibration of a vehicle on an infinite periodic track.

Framework-free core (numpy + scipy): parameters, irregularity spectra, vehicle and
track models, the fixed-vehicle and moving-vehicle (pseudo-excitation, symplectic
Floquet reduction, periodic state transition, Schur) solvers.
"""

__version__ = "0.1.0"
