"""Studies built on the library: the paper's published numbers (``paper``), fixed vs
moving model (``comparison``, figs. 4-6), Monte-Carlo vs PEM (``montecarlo_report``,
Table 4) and std against speed (``sweep``, figs. 7-9)."""
