"""Local linear regression over nearest neighbours: the forward models' fit (the static algorithms' contextual
inverse model, :mod:`sgim.memory.forward`; CHIME's models fit the same way, :func:`sgim.chime.models.local_linear`).

For a query x and its k nearest data points x_n, the ridge fit ``y ~ b + J^T (x_n - x)`` (ridge ``lambda`` on the
slopes J only) gives the prediction at the query, b, and the Jacobian J.
"""

from __future__ import annotations

import numpy as np


def ridge_fit(A: np.ndarray, Yn: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """The ridge least-squares fits ``Yn ~ A beta`` of m designs ``A`` (m, k, d + 1) whose first column is the
    intercept (not penalised), ``Yn`` (m, k, e); a row of zeros in A and Yn is a point absent from that fit.
    Returns (beta (m, d + 1, e), residual sum of squares (m,))."""
    At = A.transpose(0, 2, 1)
    reg = np.full(A.shape[2], float(ridge))
    reg[0] = 1e-12
    beta = np.linalg.solve(At @ A + np.diag(reg)[None], At @ Yn)
    r = Yn - A @ beta
    return beta, (r * r).sum(axis=(1, 2))
