"""The gear-dynamics model: parameters, derived quantities, numba kernel and Simulator.

This layer imports numpy and numba only; it knows nothing of ROS.
"""

from .derived import derive, describe, f_m_from_torque, pack, pinion_torque, static_equilibrium
from .errors import ParameterError
from .params import GearParams, LIVE, PARAM_NAMES, STRUCTURAL
from .simulator import CHANNEL_NAMES, Chunk, Events, KIND_NAMES, Samples, Simulator

__all__ = [
    'CHANNEL_NAMES', 'Chunk', 'Events', 'GearParams', 'KIND_NAMES', 'LIVE', 'PARAM_NAMES',
    'ParameterError', 'STRUCTURAL', 'Samples', 'Simulator', 'derive', 'describe',
    'f_m_from_torque', 'pack', 'pinion_torque', 'static_equilibrium',
]
