"""Ride comfort (``comfort``: EN 12299 Wb/Wd, N_MV, Sperling's Wz), running safety
(``safety``: spectral moments, Rice rates, expected peaks, dP/P0) and both of one result
(``ride``), computed from the PSDs of a result."""
