"""What one run is: its motion class, Poincare period, spectrum and Lyapunov exponent.

Pure numpy and numba on the model's arrays.  The node (live regime on /diagnostics), the
analysis of a recording and the sweeps all judge a run with these functions, so they agree.
"""
