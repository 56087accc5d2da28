"""Eq. 40 on a system whose du/dtheta depends on theta, the switch-off, and the bound rules.

Added for mutants that survived ``mutmut`` (docs/testing.md). The UAV's and the skid-steer's
ID laws are linear in their parameters, so a wrong theta passed to du/dtheta went unseen.
Here two decoupled channels with unknown input gains::

    v+ = v + T m f,   w+ = w + T k g,   theta = (m, k)

The ID law is f = (z_v - v) / (T m), so du/dtheta = diag(-(z_v - v) / (T m^2), -(z_w - w) / (T k^2))
and, with dx+/du = diag(T m, T k), eq. 40 reads, per channel (closed form written here)::

    m <- m + alpha (z_v - v) x~_v / m,   k <- k + alpha (z_w - w) x~_w / k
"""

import numpy as np
import pytest

from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.model.systems.expression import ExpressionSystem

T = 0.1


def _system() -> ExpressionSystem:
    return ExpressionSystem.from_expressions(
        states=["v", "w"], controls=["f", "g"], parameters=["m", "k"], constants={},
        drift=["v", "w"], input_matrix=[["T * m", "0"], ["0", "T * k"]],
        u_lower=[-100.0, -100.0], u_upper=[100.0, 100.0], dt=T,
    )  # fmt: skip


X = np.array([0.2, -0.1])
Z = np.array([0.5, 0.3])
THETA = np.array([2.0, 0.5])
X_MEAS = np.array([0.53, 0.36])
X_PRED = np.array([0.5, 0.3])
ALPHA = np.array([0.3, 0.2])


def _closed_form(theta=THETA, alpha=ALPHA):
    err = X_MEAS - X_PRED
    return theta + alpha * (Z - X) * err / theta


def test_eq40_matches_the_closed_form_when_du_dtheta_depends_on_theta():
    new, why = AdaptationRule(ALPHA).update(_system(), THETA, X, Z, X_MEAS, X_PRED)
    assert why == ""
    np.testing.assert_allclose(new, _closed_form(), rtol=1e-6)  # the system's du/dtheta is symbolic: exact
    assert not new.flags.writeable
    # a full (p, p) step-size matrix equal to diag(alpha) gives the same step
    full, _ = AdaptationRule(np.diag(ALPHA)).update(_system(), THETA, X, Z, X_MEAS, X_PRED)
    np.testing.assert_allclose(full, new, rtol=1e-14)


def test_a_switched_off_rule_keeps_the_estimate_and_says_nothing():
    new, why = AdaptationRule(ALPHA, enabled=False).update(_system(), THETA, X, Z, X_MEAS, X_PRED)
    assert why == ""
    np.testing.assert_array_equal(new, THETA)


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_step_onto_a_bound_is_accepted_and_one_past_it_is_named(side):
    # x~ > 0 moves both estimates up, x~ < 0 moves both down (Z - X > 0 on both channels)
    meas = X_MEAS if side == "upper" else 2 * X_PRED - X_MEAS
    free, _ = AdaptationRule(ALPHA).update(_system(), THETA, X, Z, meas, X_PRED)
    assert np.all(free > THETA) if side == "upper" else np.all(free < THETA)
    bound = np.array(free)  # the bound exactly where the step lands
    nudge = 1e-6 if side == "lower" else -1e-6
    on = AdaptationRule(ALPHA, **{side: bound})
    past = AdaptationRule(ALPHA, **{side: bound + nudge})
    landed, why = on.update(_system(), THETA, X, Z, meas, X_PRED)
    assert why == ""
    np.testing.assert_array_equal(landed, bound)
    kept, why = past.update(_system(), THETA, X, Z, meas, X_PRED)
    assert why == ("above bound: m,k" if side == "upper" else "below bound: m,k")
    np.testing.assert_array_equal(kept, THETA)
