"""The physical model's inputs: parameter sets, irregularity spectra, response channels,
the 10-dof half vehicle (eq. 26), the periodic track and its Floquet reduction
(eqs. 15-25), wheel positions and random profiles. Imports nothing above it."""
