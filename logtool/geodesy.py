"""Earth's gravity where a vehicle flies: the WGS84 normal gravity with the free-air gradient.

Latitude [rad], altitude above mean sea level [m]; gravity [m/s^2].
"""

from __future__ import annotations

from typing import Final

import numpy as np

STANDARD_GRAVITY: Final = 9.80665  # m/s^2
# WGS84 Somigliana formula (NIMA TR8350.2, eq. 4-1): equatorial gravity [m/s^2], k, e^2
_G_EQUATOR: Final = 9.7803253359
_K: Final = 0.00193185265241
_E2: Final = 0.00669437999013
FREE_AIR_GRADIENT: Final = 3.086e-6  # m/s^2 per m of altitude
# m/s^2, 1 sigma: the local anomaly against the normal gravity (tens of mGal in most places,
# up to about 300 mGal in high mountains); the error of the normal gravity as local gravity
ANOMALY_SD: Final = 5e-4
# m/s^2, 1 sigma: the standard gravity as local gravity where the place is unknown (+-0.026
# over the latitudes, -0.003 per 1000 m of altitude: 0.015 as a uniform spread)
UNKNOWN_PLACE_SD: Final = 0.015


def normal_gravity(lat: float | np.ndarray, alt: float | np.ndarray = 0.0) -> float | np.ndarray:
    """Return the normal gravity [m/s^2] at geodetic latitude `lat` [rad] and altitude `alt`
    [m above mean sea level]: 9.780 at the equator to 9.832 at the poles, -0.003 per 1000 m."""
    s2 = np.sin(lat) ** 2
    g = _G_EQUATOR * (1.0 + _K * s2) / np.sqrt(1.0 - _E2 * s2) - FREE_AIR_GRADIENT * np.asarray(alt)
    return float(g) if np.ndim(g) == 0 else g


def local_gravity(lat: np.ndarray | None, alt: np.ndarray | None) -> tuple[float, float, str]:
    """Return (gravity [m/s^2], its 1-sigma error [m/s^2], where it comes from) for a flight
    logged at latitudes `lat` [rad] and altitudes `alt` [m above sea level] (NaN: no fix):
    the normal gravity at their medians, else the standard gravity for an unknown place."""
    if lat is not None and alt is not None:
        ok = np.isfinite(lat) & np.isfinite(alt) & (np.abs(np.nan_to_num(lat)) <= np.pi / 2)
        if ok.any():
            la, al = float(np.median(lat[ok])), float(np.median(alt[ok]))
            return (float(normal_gravity(la, al)), ANOMALY_SD,
                    f'normal gravity at the logged position ({np.degrees(la):.2f} deg, '
                    f'{al:.0f} m)')
    return STANDARD_GRAVITY, UNKNOWN_PLACE_SD, 'standard gravity (the log has no position fix)'
