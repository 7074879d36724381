"""Solvers of the vehicle-track model: the fixed-vehicle comparator (``fixed``), the
paper's moving-vehicle method (``coupled`` eqs. 26-38, ``period`` eqs. 39-58, ``pem``
eqs. 14, 45-59), the harmonic-balance solver (``harmonic``), one dispatch between the
two moving solvers (``moving``) and the time-domain Monte-Carlo referee
(``montecarlo``). Imports only the model and the shared ``grids`` and ``results``."""
