"""From measured accelerations back to the track and the vehicle.

Every predicted PSD is linear in the irregularity PSD, so the model can be inverted:

- :mod:`~ridepsd.estimation.records`: measured records (time, speed, channels), their
  checks (bad samples, gaps, out-of-order stamps, stalled or saturated sensors) and CSV;
- :mod:`~ridepsd.estimation.spectra`: sections by track distance, Welch spectra per
  section and channel with their degrees of freedom, one-third-octave bands;
- :mod:`~ridepsd.estimation.roughness`: measured vs predicted bands, the maximum-
  likelihood roughness scale with its interval, FRA class probabilities;
- :mod:`~ridepsd.estimation.synthesis`: ground truth — stationary Gaussian records
  synthesized through the model's transfer functions from a known roughness.

Framework free (numpy, scipy); the unit-spectrum responses come from any solver.
"""
