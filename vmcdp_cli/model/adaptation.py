"""Gradient adaptation of the uncertain parameters (paper eq. 31-40).

After every plant step, with ``x_tilde = x_measured - x_predicted`` (the nominal
prediction under the applied control), eq. 40 gives::

    theta <- theta - alpha (du/dtheta)^T (dx+/du)^T x_tilde

``du/dtheta`` is the derivative of the ID law of eq. 7, taken before saturation as in eq. 35, and
``dx+/du = G(x, theta_hat)``. ``alpha`` is a scalar, a per-parameter vector (diagonal step) or a full
(p, p) matrix. Which state the differentiated law aims at is ``derivative``:

* ``"predicted"`` (default, the paper's form): eq. 34-35 differentiate
  ``u = G^+(x, theta) [x_hat - F(x, theta)]`` with ``x_hat = F(x, theta_hat) + G(x, theta_hat) u`` the nominal
  prediction under the control actually applied (the substitution the text after eq. 35 makes), held fixed;
* ``"target"``: the law toward the state-to-reach the planner chose. The two agree whenever the applied
  control was not saturated (then ``x_hat`` is the state-to-reach) and differ when it was.

With the r-step law (``solver.id_steps`` > 1), ``du/dtheta`` is that of its first control
(:func:`vmcdp_cli.model.multistep.control_param_jacobian`) and the paper's form aims it at the r-step nominal
prediction under the applied control followed by the law's own remaining controls
(:func:`vmcdp_cli.model.multistep.predicted_aim`).

Guard: a step that makes the estimate non-finite, leaves the configured bounds
or is rejected by the system's physical check (for the UAV, an inertia that is
not positive definite) is refused; the old estimate is kept and the reason is
recorded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vmcdp_cli.model.systems.base import ControlAffineSystem


@dataclass(frozen=True)
class AdaptationRule:
    """Eq. 40 with a step-size matrix and optional box bounds on the estimate."""

    step_size: np.ndarray  # scalar, (p,) or (p, p)
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    enabled: bool = True
    derivative: str = "predicted"  # "predicted" (eq. 34-35 as written) or "target"

    def gain(self, p: int) -> np.ndarray:
        a = np.asarray(self.step_size, dtype=float)
        if a.ndim == 0:
            return a * np.eye(p)
        if a.ndim == 1:
            return np.diag(a)
        return a

    def update(
        self,
        system: ControlAffineSystem,
        theta_hat: np.ndarray,
        x: np.ndarray,
        target: np.ndarray,
        x_measured: np.ndarray,
        x_predicted: np.ndarray,
    ) -> tuple[np.ndarray, str]:
        """One eq. 40 step.

        Parameters
        ----------
        theta_hat : ndarray, shape (p,)
        x : ndarray, shape (n,)
            State at which the control was computed.
        target : ndarray, shape (k,)
            The state-to-reach the control was computed toward (used by ``derivative="target"``).
        x_measured, x_predicted : ndarray, shape (n,)

        Returns
        -------
        theta_new : ndarray, shape (p,)
            A new read-only array (the old one when the step is rejected).
        rejected : str
            Empty, or why the step was refused.
        """
        theta_hat = np.asarray(theta_hat, dtype=float)
        if not self.enabled or system.p == 0:
            return theta_hat, ""
        x_tilde = system.state_difference(x_measured, x_predicted)
        aim = system.project(np.asarray(x_predicted, dtype=float)) if self.derivative == "predicted" else target
        r = int(getattr(system, "id_steps", 1))
        if r > 1 and self.derivative == "predicted":
            from vmcdp_cli.model.multistep import predicted_aim

            aim = predicted_aim(system, x[None], system.target_state(x[None], target)[0], x_predicted, theta_hat, r)
        du_dtheta = system.control_param_jacobian(x[None], aim, theta_hat)  # (m, p)
        dx_du = system.state_control_jacobian(x[None], theta_hat)  # (n, m)
        with np.errstate(all="ignore"):  # a non-finite proposal is refused just below
            gradient = du_dtheta.T @ dx_du.T @ x_tilde
            proposal = theta_hat - self.gain(system.p) @ gradient
        if not np.all(np.isfinite(proposal)):
            return theta_hat, "non-finite estimate"
        if self.lower is not None and np.any(proposal < self.lower):
            bad = np.flatnonzero(proposal < self.lower)
            return theta_hat, "below bound: " + ",".join(system.param_names[i] for i in bad)
        if self.upper is not None and np.any(proposal > self.upper):
            bad = np.flatnonzero(proposal > self.upper)
            return theta_hat, "above bound: " + ",".join(system.param_names[i] for i in bad)
        ok, why = system.params_admissible(proposal)
        if not ok:
            return theta_hat, why
        proposal.flags.writeable = False
        return proposal, ""
