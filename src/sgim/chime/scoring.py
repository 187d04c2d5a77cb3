"""How CHIME scores its models and candidates (paper section 4.2): competence, explained share, coverage,
commandability, mirrors, novelty, and the screen of context spaces (see :mod:`sgim.chime.discovery`).

All on a model's test rows (its newest ``window`` data points where the output changed), in normalised
units; a model's leave-one-out residuals there are kept for the rest of an analysis.
"""

from __future__ import annotations

import numpy as np

from .data import ModelData
from .models import ACTIONS, ModelSpec, context_value, forward_errors, forward_residuals, model_competence, test_rows
from .params import COMMAND_TOLERANCE, MIRROR_TOLERANCE

SCREENED = 3        # context spaces scored in full at each step of a context search, after the screen
SCREEN_K = 5        # test rows whose residuals predict a row's in the screen
SCREEN_ROWS = 100   # the newest test rows the screen uses


class Measures:
    """The measures of an analysis over a :class:`~sgim.chime.modelset.ModelSet` (``self.models``)."""

    def __init__(self, models) -> None:
        self.models = models
        self._residuals: dict[int, tuple] = {}   # (data, n, its leave-one-out residuals on its test rows), in an analysis

    @property
    def p(self):
        return self.models.params

    def competence(self, data: ModelData, explained: bool = False):
        """Competence on the newest data (leave-one-out); with ``explained``, also the share explained of the
        error of the best trivial prediction: ``1 - e / e_trivial`` (:meth:`trivial_error`)."""
        data.refresh(self.models.store)
        if len(data) < 2:
            return (0.0, 0.0) if explained else 0.0
        rows = test_rows(data, self.p.window)
        e = self._errors_at_test_rows(data, rows).mean()
        comp = float(model_competence(e, self.p.slope))
        if not explained:
            return comp
        return comp, (1.0 - e / self.trivial_error(data.spec.output, rows)) if len(rows) else 0.0

    def trivial_error(self, space: str, rows: np.ndarray) -> float:
        """Error of the best trivial prediction of ``space`` at ``rows``: no change, the mean change, or the mean
        value (normalised units)."""
        store = self.models.store
        sp = self.models.spaces[space]
        after, before = sp.normalise(store.after[space][rows]), sp.normalise(store.before[space][rows])
        errors = [np.linalg.norm(after - after.mean(axis=0), axis=1).mean()]
        if np.all(np.isfinite(before)):
            change = after - before
            errors += [np.linalg.norm(change, axis=1).mean(), np.linalg.norm(change - change.mean(axis=0), axis=1).mean()]
        return max(float(min(errors)), 1e-12)

    def errors(self, data: ModelData, rows: np.ndarray) -> np.ndarray:
        return forward_errors(self.models.store, data, rows, self.p.neighbours, self.p.ridge)

    def residuals(self, data: ModelData) -> np.ndarray:
        """The leave-one-out residuals of ``data``'s model on its test rows (kept for the rest of the analysis)."""
        got = self._residuals.get(id(data))
        if got is None or got[0] is not data or got[1] != data.n:
            r = forward_residuals(self.models.store, data, test_rows(data, self.p.window), self.p.neighbours, self.p.ridge)
            got = self._residuals[id(data)] = (data, data.n, r)
        return got[2]

    def _errors_at_test_rows(self, data: ModelData, rows: np.ndarray) -> np.ndarray:
        e = np.linalg.norm(self.residuals(data), axis=1)
        return np.where(np.isfinite(e), e, 1.0)

    def needed(self, space: str) -> float:
        """Data points a candidate of output ``space`` needs, once the store holds more than ``max_data``
        transitions (a model's window of chances; ``min_data`` before): ``min(min_data, max(min_rare, coverage x
        its changes))``, so an output that changed rarely can be scored from the share of its changes a model
        must cover, and the need grows with the changes up to ``min_data`` (the button, changed 61 times in
        10,000 Setup3 episodes, 38 of them with cylinder 1 moving and 30 with cylinder 2: 31 points, not 50)."""
        store = self.models.store
        if store.n <= self.p.max_data:
            return self.p.min_data
        changes = int(np.count_nonzero(store.changed[space][: store.n]))
        return min(self.p.min_data, max(self.p.min_rare, self.p.coverage * changes))

    def score(self, spec: ModelSpec, budget: list[int]) -> tuple[float, ModelData] | None:
        """Competence of a candidate spec on its data, 0 when it explains less than ``min_explained`` of the
        data's spread or applies at less than ``coverage`` of its output's changes (None without enough data);
        costs one unit of budget."""
        data = ModelData(spec, self.p.max_data).refresh(self.models.store)
        if len(data) < max(2, self.needed(spec.output)):
            return None
        budget[0] -= 1
        comp, explained = self.competence(data, explained=True)
        coverage = data.total / max(1, self.pair_count(spec.input, spec.output))
        if explained < self.p.min_explained or coverage < self.p.coverage:
            comp = 0.0
        return comp, data

    def cross(self, other, rows: np.ndarray) -> float:
        """The score of the model ``other`` on the given store rows (another model's data)."""
        e = self.errors(other.data, rows).mean()
        return float(model_competence(e, self.p.slope)) - self.p.context_gain * len(other.spec.context)

    def explained(self, space: str) -> float:
        """How well ``space`` is explained by its active models: the best share of the trivial error explained
        on their own data (0 without a model)."""
        best = 0.0
        for m in self.models.models_of(space):
            rows = test_rows(m.data, self.p.window)
            if rows.size:
                best = max(best, 1.0 - self._errors_at_test_rows(m.data, rows).mean() / self.trivial_error(space, rows))
        return best

    def commandable(self, space: str, data: ModelData) -> float:
        """How well the input ``space`` can be commanded where ``data``'s output moves, relative to anywhere:
        the share of the test rows of ``data`` (where its output changed) at which a model of ``space``
        predicts that space's change within ``COMMAND_TOLERANCE`` of its size, over the same share on the test
        rows of those models' own data (0 when they command it nowhere).  cylinder1_rel cannot be commanded
        where cylinder 1 moves (it moves there because cylinder 1 does, which its model does not say: 0.3 of
        its usual share); cylinder 1 can be where it pushes cylinder 2, as well as its push model commands it
        anywhere (a push model is imprecise everywhere, which is no reason to refuse it as an input)."""
        rows = test_rows(data, self.p.window)
        if not rows.size:
            return 0.0
        own = [test_rows(o.data, self.p.window) for o in self.models.models_of(space)]
        usual = max((self._commanded(space, r).mean() for r in own if r.size), default=0.0)
        return float(self._commanded(space, rows).mean() / usual) if usual > 0 else 0.0

    def _commanded(self, space: str, rows: np.ndarray) -> np.ndarray:
        """Whether a model of ``space`` predicts its change within ``COMMAND_TOLERANCE`` of its size, per store row."""
        store = self.models.store
        size = np.linalg.norm((store.after[space][rows] - store.before[space][rows]) / self.models.spaces[space].range, axis=1)
        ok = np.zeros(rows.size, dtype=bool)
        for o in self.models.models_of(space):
            ok |= self.errors(o.data, rows) <= COMMAND_TOLERANCE * size
        return ok

    def novelty(self, data: ModelData, others) -> float:
        """Share of the data points (test rows) of ``data`` that its model explains and none of ``others`` does
        (see :meth:`explains`)."""
        rows = test_rows(data, self.p.window)
        if not rows.size:
            return 0.0
        mine = self.explains(self._errors_at_test_rows(data, rows), data.spec.output, rows)
        known = np.zeros(rows.size, dtype=bool)
        for o in others:
            known |= self.explains(self.errors(o.data, rows), data.spec.output, rows)
        return float(np.mean(mine & ~known))

    def explains(self, errors: np.ndarray, space: str, rows: np.ndarray) -> np.ndarray:
        """Whether a model's errors at store ``rows`` explain the change of ``space`` there: smaller than the
        error of predicting no change, ``|delta u|``, by the share ``min_explained`` (a model that predicts
        nothing explains no push); where the space had no value before (an event), a competence of its error
        of at least ``keep_competence``."""
        store, sp = self.models.store, self.models.spaces[space]
        still = np.linalg.norm((store.after[space][rows] - store.before[space][rows]) / sp.range, axis=1)
        loose = model_competence(errors, self.p.slope) >= self.p.keep_competence
        return np.where(np.isfinite(still), errors <= (1.0 - self.p.min_explained) * still, loose)

    def mirrors(self, space: str, data: ModelData) -> bool:
        """Whether the input ``space`` of ``data``'s candidate is a view of its output: on the candidate's newest
        ``window`` data points (where the input changed) a linear map of the output's change predicts the input's
        change within ``MIRROR_TOLERANCE`` of its size at ``mirror`` of them (robot and cylinder1_rel =
        cylinder1 - robot while cylinder 1 stays put; cylinder1 and cylinder1_rel_button = cylinder1 - button): a
        mirror moves because the output moves.  A hand that carries a pen is no mirror of it: the hand also
        moves without the pen."""
        store, j = self.models.store, data.spec.output
        rows = data.rows[-self.p.window:]
        di = (store.after[space][rows] - store.before[space][rows]) / self.models.spaces[space].range
        dj = (store.after[j][rows] - store.before[j][rows]) / self.models.spaces[j].range
        ok = np.isfinite(di).all(axis=1) & np.isfinite(dj).all(axis=1)
        if ok.sum() < 2:
            return False
        A = np.concatenate([dj[ok], np.ones((int(ok.sum()), 1))], axis=1)
        fit = A @ np.linalg.lstsq(A, di[ok], rcond=None)[0]
        close = np.linalg.norm(fit - di[ok], axis=1) <= MIRROR_TOLERANCE * np.linalg.norm(di[ok], axis=1)
        return float(close.sum()) >= self.p.mirror * len(rows)

    def pair_count(self, i: str, j: str) -> int:
        """Transitions where ``j`` changed, and ``i`` too (any for the primitives)."""
        store = self.models.store
        hit = store.changed[j][: store.n]
        if i != ACTIONS:
            hit = hit & store.changed[i][: store.n]
        return int(np.count_nonzero(hit))

    def form_score(self, spec: ModelSpec, competence: float) -> float:
        """Competence, with ``context_gain`` added for the change form: a change model does not depend on where
        things are (it generalises to a new place, which planning needs), so a value model must be better by
        as much as a context must."""
        return competence + (self.p.context_gain if spec.relative else 0.0)

    def screened(self, data: ModelData, names: list[str]) -> list[str]:
        """The ``SCREENED`` context spaces of ``names`` that best explain the leave-one-out residuals of ``data``'s
        model on its newest ``SCREEN_ROWS`` test rows: each residual is predicted by the mean residual of the
        ``SCREEN_K`` test rows
        nearest in that context alone (itself left out, neighbours among the rows where the context has a value),
        and the contexts are ranked by the share of the residuals' spread so explained (a cheap screen before
        the full scoring of the best few); a row where the context has no value explains nothing of its
        residual (on Setup1, ``drawing@start`` has a value at a quarter of ``hand <- actions``'s rows and
        ranked first, explaining 0.95 of the rest, where it explains nothing)."""
        if len(names) <= SCREENED:
            return names
        store = self.models.store
        rows = test_rows(data, self.p.window)
        r = self.residuals(data)
        ok = np.isfinite(r).all(axis=1)
        ok[: max(0, len(ok) - SCREEN_ROWS)] = False
        if ok.sum() <= SCREEN_K:
            return names[:SCREENED]
        rows, r = rows[ok], r[ok]
        unexplained = ((r - r.mean(axis=0)) ** 2).sum(axis=1)
        spread = unexplained.sum() + 1e-12
        share = []
        for name in names:
            z = context_value(store, name, rows)
            fin = np.isfinite(z).all(axis=1)
            if fin.sum() <= SCREEN_K:
                share.append(-np.inf)
                continue
            z, rf = z[fin], r[fin]
            d2 = ((z[:, None, :] - z[None, :, :]) ** 2).sum(axis=2) + np.diag(np.full(len(z), np.inf))
            near = np.argpartition(d2, SCREEN_K - 1, axis=1)[:, :SCREEN_K]
            fit = rf[near].mean(axis=1)
            share.append(1.0 - (((rf - fit) ** 2).sum() + unexplained[~fin].sum()) / spread)
        order = np.argsort(-np.asarray(share), kind="stable")
        return [names[int(i)] for i in order[:SCREENED]]
