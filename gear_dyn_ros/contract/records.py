"""Names of the MCAP metadata records the recorder writes at the start of every file.

The reader, ``analyze`` and ``replay`` find a run's parameters and ground truth by these names.
"""

PARAMETERS_RECORD = 'gear_dyn_parameters'       # the full parameter set (JSON values)
RECORDING_RECORD = 'gear_dyn_recording'         # who recorded, when, how
GROUND_TRUTH_RECORD = 'gear_dyn_ground_truth'   # scenario text and fault values

# The chunk compressions a recording may use (the `record_compression` parameter's choices):
# the node's settings offer what the file format writes, without loading the writer.
COMPRESSIONS = ('zstd', 'lz4', 'none')
