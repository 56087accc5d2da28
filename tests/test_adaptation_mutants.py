"""Eq. 40 where the two derivative forms part, at r = 1 and r = 2, and the guard's reporting.

Added for the mutants of ``vmcdp_cli/model/adaptation.py`` that survived ``mutmut`` (docs/testing.md,
docs/mutation/adaptation.triage.md). The system is two decoupled channels with unknown input gains::

    v+ = v + T m f,   w+ = w + T k g,   theta = (m, k),   |f|, |g| <= 1

so dx+/du = D = diag(T m, T k). The r-step law (issue 10) toward an aim ``a`` is, per channel, r equal
controls ``(a - x) / (r T m)`` (the minimum-norm deadbeat sequence: U = [D .. D]^+ (a - x)), hence
du_0/dm = -(a_v - v) / (r T m^2), and eq. 40 reads, per channel (closed form written here)::

    m <- m + alpha (a_v - v) x~_v / (r m),   k <- k + alpha (a_w - w) x~_w / (r k)

The aim ``a`` is the target for ``derivative="target"``; for the paper's form it is the nominal prediction
``x_hat`` at r = 1 and, at r = 2, the applied control followed by the law's own second control toward the
target: ``x_hat + (z - x) / 2``.
"""

import warnings

import numpy as np
import pytest

from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.model.systems.expression import ExpressionSystem

T = 0.1
X = np.array([0.2, -0.1])
Z = np.array([0.5, 0.3])  # distinct components: a law aimed at the wrong point is seen on both channels
THETA = np.array([2.0, 0.5])
ALPHA = np.array([0.3, 0.2])
ERROR = np.array([0.03, 0.06])  # x_measured - x_predicted


def _system(r: int = 1) -> ExpressionSystem:
    return ExpressionSystem.from_expressions(
        states=["v", "w"], controls=["f", "g"], parameters=["m", "k"], constants={},
        drift=["v", "w"], input_matrix=[["T * m", "0"], ["0", "T * k"]],
        u_lower=[-1.0, -1.0], u_upper=[1.0, 1.0], dt=T, compiled=False, id_steps=r,
    )  # fmt: skip


def _saturated_step(system):
    """x_predicted, x_measured of one step toward Z whose control saturates (the premise is asserted)."""
    u, u_raw = system.id_control(X[None], Z, THETA)
    assert np.any(np.abs(u_raw) > 1.0)  # saturated: the nominal prediction is not the target
    x_pred = system.step(X[None], u, THETA)[0]
    assert np.max(np.abs(x_pred - Z)) > 0.05
    return x_pred, x_pred + ERROR


def _closed_form(aim, r):
    return THETA + ALPHA * (aim - X) * ERROR / (r * THETA)


@pytest.mark.parametrize("r", [1, 2])
@pytest.mark.parametrize("form", ["target", "predicted"])
def test_each_form_matches_its_closed_form_on_a_saturated_step(form, r):
    system = _system(r)
    x_pred, x_meas = _saturated_step(system)
    aim = {"target": Z, "predicted": x_pred if r == 1 else x_pred + (Z - X) / 2}[form]
    new, why = AdaptationRule(ALPHA, derivative=form).update(system, THETA, X, Z, x_meas, x_pred)
    assert why == ""
    # r = 1: the symbolic du/dtheta is exact; r = 2: central differences of the law (step 1e-6 |theta|)
    np.testing.assert_allclose(new, _closed_form(aim, r), rtol=0, atol=1e-8 if r == 2 else 1e-12)
    other = {"target": "predicted", "predicted": "target"}[form]
    new_other, _ = AdaptationRule(ALPHA, derivative=other).update(system, THETA, X, Z, x_meas, x_pred)
    assert np.max(np.abs(new - new_other)) > 1e-4  # saturated: the two forms part


def test_a_refused_non_finite_step_raises_no_floating_point_warning():
    system = _system()
    x_pred, _ = _saturated_step(system)
    x_meas = x_pred + np.array([1e308, -1e308])  # the gradient overflows to +-inf, inf - inf = nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the refusal is the handling: nothing may reach the user's log
        with np.errstate(all="warn"):  # whatever the caller's numpy settings
            new, why = AdaptationRule(np.asarray(1e10)).update(system, THETA, X, Z, x_meas, x_pred)
    assert why == "non-finite estimate"
    np.testing.assert_array_equal(new, THETA)


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_refused_step_names_only_the_parameters_past_their_bound(side):
    system = _system()
    x_pred, x_meas = _saturated_step(system)
    if side == "lower":
        x_meas = x_pred - ERROR  # x~ < 0 with a - x > 0 on both channels: both estimates move down
    free, why = AdaptationRule(ALPHA).update(system, THETA, X, Z, x_meas, x_pred)
    assert why == ""
    assert np.all(free < THETA) if side == "lower" else np.all(free > THETA)
    # m lands exactly on its bound (allowed), k goes past its bound by 1e-6
    bound = np.array(free) + (np.array([0.0, 1e-6]) if side == "lower" else np.array([0.0, -1e-6]))
    kept, why = AdaptationRule(ALPHA, **{side: bound}).update(system, THETA, X, Z, x_meas, x_pred)
    assert why == ("below bound: k" if side == "lower" else "above bound: k")
    np.testing.assert_array_equal(kept, THETA)
