"""Local linear regression over nearest neighbours: the forward models' fit (the static algorithms' contextual
inverse model, :mod:`sgim.memory.forward`).

For a query x and its k nearest data points x_n, the ridge fit ``y ~ b + J^T (x_n - x)`` (ridge ``lambda`` on the
slopes J only) gives the prediction at the query, b, and the Jacobian J.
"""

from __future__ import annotations

import numpy as np


def local_linear(X: np.ndarray, Y: np.ndarray, Q: np.ndarray, nn: np.ndarray, ridge: float, residual: bool = False):
    """Ridge local linear fits around each query row of ``Q`` (m, d) over the rows ``nn`` (m, k) of ``X`` (., d)
    and ``Y`` (., e): (predictions (m, e), Jacobians (m, d, e)); with ``residual`` also the root mean square
    residual norm of each fit over its neighbours (the local noise, (m,))."""
    m, k = nn.shape
    A = np.empty((m, k, X.shape[1] + 1))
    A[:, :, 0] = 1.0
    np.subtract(X[nn], Q[:, None, :], out=A[:, :, 1:])           # [1, x_n - x]
    beta, rss = ridge_fit(A, Y[nn], ridge)
    if residual:
        return beta[:, 0, :], beta[:, 1:, :], np.sqrt(rss / k)
    return beta[:, 0, :], beta[:, 1:, :]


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
