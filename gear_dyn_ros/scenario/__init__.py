"""Operating scenarios: the YAML format, the shipped files, the cursor, the offline driver.

A scenario scripts parameters over simulation time.  The node (``ros/node/scenario_driver.py``)
and the offline driver (:mod:`.offline`) apply the same changes at the same step boundaries.
"""
