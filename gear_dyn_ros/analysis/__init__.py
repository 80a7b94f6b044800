"""Analysis of runs: spectra, Poincare maps, Lyapunov exponents, bifurcation sweeps, reports.

Import the submodules directly (``analysis.analyze``, ``analysis.sweep``, ...); this package
imports nothing heavy on its own so that the ROS node never pays for matplotlib.
"""
