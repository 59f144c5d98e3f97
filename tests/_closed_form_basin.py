"""A return map whose LQR basin is known in closed form (shared by the basin tests).

q1⁺ = 1.5 q1 + u, q2⁺ = 0.5 q2, |u| ≤ 0.5 under LQR: a start is recoverable iff
|q1| < b·u_max/(a − 1) = 0.5/(1.5 − 1) = 1.
"""

from __future__ import annotations

import numpy as np

from ipmc.poincare import LinearFeedback, LinearReturnMap, dlqr

KW = dict(q_star=[0, 0], half_width=(1.9, 1.0), n_steps=80, tol=1e-6)
GRID = (9, 5)  # points per axis of the basin grid
XS = np.linspace(-1.9, 1.9, GRID[0])  # its first axis


def closed_form_case():
    """(map, LQR controller saturated at ±0.5)."""
    m = LinearReturnMap(np.diag([1.5, 0.5]), np.array([[1.0], [0.0]]), fall_radius=5.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    return m, LinearFeedback(K=K, q_star=[0, 0], u_star=0.0, u_min=-0.5, u_max=0.5)
