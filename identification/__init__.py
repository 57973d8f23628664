"""Airframe parameter identification from flight logs (manual 000 tables 3-6).

Least squares per parameter group (motor map and T_m, c_T, c_M/J_zz, J_xx/J_yy, drag; the combined
throttle map without RPM) and an augmented-state EKF; every parameter is either identified with a
standard error or reported as not identifiable with the reason. SI units, body FRD, world NED.
"""

from identification.airframe_id import IdentificationResult, identify_airframe
from identification.estimate import (
    PARAMETERS,
    FitQuality,
    Identifiability,
    ParameterEstimate,
)
from identification.least_squares import IdentificationError

__all__ = [
    'PARAMETERS',
    'FitQuality',
    'Identifiability',
    'IdentificationError',
    'IdentificationResult',
    'ParameterEstimate',
    'identify_airframe',
]
