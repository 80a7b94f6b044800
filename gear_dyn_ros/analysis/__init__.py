"""Analysis of runs and of parameter space.

``run/`` analyses one recording, ``explore/`` sweeps and maps parameters on the lane kernel (on
Dask), ``nvh/`` is the order-domain NVH analysis, ``plots/`` draws the figures, and
:mod:`.reproduce` reruns the paper's Section 3.  Import the submodules directly; this package
imports nothing heavy on its own so that the ROS node never pays for matplotlib.
"""
