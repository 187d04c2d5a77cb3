"""CHIME models M_T : (S_T, C_i) -> Omega_j and their local regression (paper section 4.2; Manoury et al. 2019).

A model is a triple (input C_i, output Omega_j, context S_T), as in the
CHIME author's public code, plus its *form*:

* input: ``"actions"`` (the primitive a, in A) or an observable space;
* output: an observable space;
* context: zero or more context spaces: a space the environment returns at
  reset (``cylinder1_radius``) or the value of an observable at the start of
  the primitive (``<space>@start``, e.g. ``cylinder1_rel@start``; parsed by
  :func:`started`);
* form: *change* (``relative``): the model maps the change of its input
  space during the primitive to the change of its output,
  ``delta u_j = M(s, delta u_i)`` (a primitive input is the primitive itself);
  or *value* (absolute): ``u_j(after) = M(s, u_i(after))``.  Outcomes,
  changes and contexts are in their spaces normalised to the unit box
  (a change by the space's range).

Forward model M (local linear regression over nearest neighbours): for a
query x = (s, c), the k nearest data points x_n (Euclidean, normalised
units; :class:`~sgim.chime.data.ModelData`) give a ridge fit
y ~ b + J^T (x_n - x) (ridge ``lambda`` on J only), and M(x) = b, with
Jacobian J.  The inverse model L_T inverts it (:mod:`sgim.chime.inverse`).

Competence of a model (the CHIME author's formula), from the mean
normalised forward error e over its last ``window`` data points, each
predicted from the others (leave-one-out):

    e = mean_n || M_{-n}(x_n) - y_n ||,     competence = max(0, min(1, (1 - e^2) / exp(slope * e)))

(with the default slope 5: e = 0.1 gives 0.60, e = 0.2 gives 0.35, e = 0.25 gives 0.27).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

ACTIONS = "actions"
START = "@start"


def start_name(space: str) -> str:
    """The context name of an observable's value at the start of the primitive: ``<space>@start``."""
    return space + START


def started(name: str) -> str | None:
    """The observable of a ``<space>@start`` context name, None for another name (an environment context)."""
    return name[: -len(START)] if name.endswith(START) else None


@dataclass(frozen=True)
class ModelSpec:
    """What a model maps: input, output, context spaces and form (see the module docstring)."""

    input: str
    output: str
    context: tuple[str, ...] = ()
    relative: bool = True

    def label(self) -> str:
        ctx = f" | {', '.join(self.context)}" if self.context else ""
        return f"{self.output} <- {self.input}{ctx}" + (" (change)" if self.relative else " (value)")

    def with_context(self, name: str) -> "ModelSpec":
        return ModelSpec(self.input, self.output, tuple(sorted(self.context + (name,))), self.relative)

    def other_form(self) -> "ModelSpec":
        return ModelSpec(self.input, self.output, self.context, not self.relative)

    def as_dict(self) -> dict:
        return {"inputs": [self.input], "output": self.output, "context": list(self.context),
                "form": "change" if self.relative else "value"}


def model_competence(e, slope: float):
    """max(0, min(1, (1 - e^2) / exp(slope * e))) of the normalised forward error e."""
    e = np.asarray(e, dtype=float)
    return np.clip((1.0 - e * e) / np.exp(slope * e), 0.0, 1.0)


# ------------------------------------------------------------------ features
def context_value(store, name: str, rows: np.ndarray) -> np.ndarray:
    """Context ``name`` at store ``rows``, normalised: ``<space>@start`` or an environment context space."""
    k = started(name)
    if k is not None and k in store.spaces:
        return store.spaces[k].normalise(store.before[k][rows])
    return store.contexts[name].normalise(store.context[name][rows])


def features(store, spec: ModelSpec, rows: np.ndarray):
    """(S, C, Y, train, changed) of ``spec`` at store ``rows``: normalised context, input and output, which rows
    the model learns from (its input changed, every feature finite) and at which of them the output changed."""
    rows = np.asarray(rows, dtype=np.int64)
    S = (np.concatenate([context_value(store, c, rows) for c in spec.context], axis=1) if spec.context
         else np.zeros((len(rows), 0)))
    out = store.spaces[spec.output]
    train = np.ones(len(rows), dtype=bool)
    if spec.relative:
        Y = (store.after[spec.output][rows] - store.before[spec.output][rows]) / out.range
    else:
        Y = out.normalise(store.after[spec.output][rows])
    if spec.input == ACTIONS:
        C = store.action_space.normalise(store.action[rows])
    else:
        sp = store.spaces[spec.input]
        train &= store.changed[spec.input][rows]
        if spec.relative:
            C = (store.after[spec.input][rows] - store.before[spec.input][rows]) / sp.range
        else:
            C = sp.normalise(store.after[spec.input][rows])
    train &= np.isfinite(S).all(axis=1) & np.isfinite(C).all(axis=1) & np.isfinite(Y).all(axis=1)
    return S, C, Y, train, train & store.changed[spec.output][rows]


# ------------------------------------------------------------ local regression
def beside(s: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The rows (s, c_i), (m, ds + dc): the context ``s`` (ds,) beside each row of ``c`` (m, dc)."""
    x = np.empty((len(c), s.size + c.shape[1]))
    x[:, : s.size] = s
    x[:, s.size:] = c
    return x


@functools.lru_cache(maxsize=None)
def _ridge(d: int, ridge: float) -> np.ndarray:
    """diag(1e-12, ridge, ..., ridge) of a fit with d slopes (read-only)."""
    reg = np.full(d + 1, ridge)
    reg[0] = 1e-12
    out = np.diag(reg)
    out.flags.writeable = False
    return out


def local_linear(dX: np.ndarray, Yn: np.ndarray, ridge: float, residual: bool = False):
    """Ridge local linear fits around each query from its k neighbours' offsets ``dX = X[nn] - Q[:, None, :]``
    (m, k, d) and outputs ``Yn = Y[nn]`` (m, k, e): (predictions (m, e), Jacobians (m, d, e)); with ``residual``
    also the root mean square residual norm of each fit over its neighbours (the local noise, (m,))."""
    m, k, d = dX.shape
    A = np.empty((m, k, d + 1))                                 # (1, dX)
    A[:, :, 0] = 1.0
    A[:, :, 1:] = dX
    AtA = np.einsum("mki,mkj->mij", A, A)
    AtA += _ridge(d, ridge)
    beta = np.linalg.solve(AtA, np.einsum("mki,mke->mie", A, Yn))
    if residual:
        r = Yn - np.einsum("mki,mie->mke", A, beta)
        return beta[:, 0, :], beta[:, 1:, :], np.sqrt((r ** 2).sum(axis=2).mean(axis=1))
    return beta[:, 0, :], beta[:, 1:, :]


def forward_residuals(store, data, rows: np.ndarray, k: int, ridge: float) -> np.ndarray:
    """y_n - M_{-n}(x_n) at store ``rows`` (each predicted without itself), (m, e); NaN where the model does
    not apply (its input did not change there, or a feature is missing)."""
    rows = np.asarray(rows, dtype=np.int64)
    S, C, Y, valid, _ = features(store, data.spec, rows)
    out = np.full(Y.shape, np.nan)
    if valid.any() and len(data) > 1:
        Q = np.concatenate([S[valid], C[valid]], axis=1)
        nn = data.neighbours(Q, k, exclude=rows[valid])
        if nn.shape[1]:
            out[valid] = Y[valid] - local_linear(data.X[nn] - Q[:, None, :], data.Y[nn], ridge)[0]
    return out


def forward_errors(store, data, rows: np.ndarray, k: int, ridge: float) -> np.ndarray:
    """|| M_{-n}(x_n) - y_n || at store ``rows`` (each predicted without itself); 1 where the model does not
    apply (its input did not change there, or a feature is missing), so another model's data can be scored."""
    e = np.linalg.norm(forward_residuals(store, data, rows, k, ridge), axis=1)
    return np.where(np.isfinite(e), e, 1.0)


def test_rows(data, window: int) -> np.ndarray:
    """The store rows a model is scored on: its last ``window`` data points where the output changed."""
    return data.rows[data.changed][-int(window):]
