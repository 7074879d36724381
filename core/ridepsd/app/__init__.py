"""Applications: the ``ridepsd`` command line (``cli``) and fleet runs on Dask
(``fleet``)."""
