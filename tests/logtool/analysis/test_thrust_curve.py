"""Thrust curves for sizing a weak rotor's deficit (logtool.analysis.thrust_curve)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from logtool.analysis.thrust_curve import BETA, BETA_RANGE, thrust_curve


def _log(autopilot: str, params: dict, topics: tuple[str, ...] = ()) -> SimpleNamespace:
    return SimpleNamespace(parameters=params, source=SimpleNamespace(autopilot=autopilot),
                           topics=dict.fromkeys(topics))


def _limits(floor: float, ceiling: float) -> SimpleNamespace:
    return SimpleNamespace(floor=np.full(4, floor), ceiling=np.full(4, ceiling))


def test_motor_map_is_exact() -> None:
    frame = SimpleNamespace(C_r=750.0, w_b=150.0)
    c = thrust_curve(frame)
    assert c.known and c.ratio(0.5, 0.6) == pytest.approx(((375 + 150) / (450 + 150)) ** 2)
    lo, hi = c.deficit_range(0.5, 0.6)
    assert lo == pytest.approx(hi)


def test_assumed_affine_speed_map_with_its_range() -> None:
    c = thrust_curve(None, _log('px4', {}))
    assert not c.known and f'assumed {BETA:g}' in c.text
    assert 1 - c.ratio(0.5, 0.6) == pytest.approx(1 - ((0.5 + BETA) / (0.6 + BETA)) ** 2)
    lo, hi = c.deficit_range(0.5, 0.6)
    assert lo == pytest.approx(1 - ((0.5 + BETA_RANGE[1]) / (0.6 + BETA_RANGE[1])) ** 2)
    assert hi == pytest.approx(1 - ((0.5 + BETA_RANGE[0]) / (0.6 + BETA_RANGE[0])) ** 2)
    assert lo < 1 - c.ratio(0.5, 0.6) < hi


def test_ardupilot_expo_over_the_spin_range() -> None:
    """AP_MotorsMulticopter: thrust ~ (1 - e) a + e a^2, a between MOT_SPIN_MIN and MAX."""
    c = thrust_curve(None, _log('ardupilot', {'MOT_THST_EXPO': 0.5}), _limits(0.15, 0.95))
    a = lambda s: (s - 0.15) / 0.8   # noqa: E731
    f = lambda s: 0.5 * a(s) + 0.5 * a(s) ** 2   # noqa: E731
    assert c.ratio(0.5, 0.6) == pytest.approx(f(0.5) / f(0.6))
    assert 'MOT_THST_EXPO 0.5 (the log' in c.text
    default = thrust_curve(None, _log('ardupilot', {'MOT_THST_EXPO': 0.65}), _limits(0.15, 0.95))
    assert "ArduPilot's default" in default.text and '0.50-0.80' in default.text


def test_px4_thr_mdl_fac() -> None:
    # actuator_motors: the thrust demand before the curve, so thrust ~ command
    demand = thrust_curve(None, _log('px4', {'THR_MDL_FAC': 0.7}, ('actuator_motors',)))
    assert demand.ratio(0.5, 0.6) == pytest.approx(0.5 / 0.6)
    # PWM outputs: rel_thrust = f p^2 + (1 - f) p
    pwm = thrust_curve(None, _log('px4', {'THR_MDL_FAC': 0.7}))
    assert pwm.ratio(0.5, 0.6) == pytest.approx((0.7 * 0.25 + 0.15) / (0.7 * 0.36 + 0.18))
    # 0 is PX4's uncalibrated default: not a physical curve, the assumption applies
    assert 'assumed' in thrust_curve(None, _log('px4', {'THR_MDL_FAC': 0.0})).text
