"""CHIME's analysis of its model set: score, controllable, drop, refine, discover (paper section 4.2).

Every ``analyse_every`` episodes from episode ``analyse_from``
(:meth:`Analysis.analyse`):

1. *Score* every active model: its competence (:mod:`sgim.chime.models`) on
   its newest data.
2. *Controllable*: an observable space becomes controllable (an input of
   higher models, the paper's Omega_cont) once one of its models has held
   competence >= ``controllable_competence`` for ``controllable_hold``
   episodes.
3. *Drop* a model whose competence has stayed below ``disable_competence``,
   or that has explained less than ``min_explained`` of the trivial
   prediction's error (the gate a candidate passes to be kept: a push model
   without context predicts "nothing moves"), for ``disable_hold`` episodes
   without rising by ``disable_progress`` over that time (useless), or that is *beaten*: it explains less than a share
   ``novelty`` of its own data that the other active models of its output do
   not explain, and one of them scores better on its data.  A data point is
   *explained* by a model when the competence of its error there,
   ``competence(e_n)``, is >= ``keep_competence``; a model's *score* is its
   competence minus ``context_gain`` per context space (so a model without
   context is preferred at equal fit).
4. *Refine* ("if the new data contradict previous data, add context
   spaces"): every model whose data have grown by ``retry_growth`` since it
   last tried tries candidate context spaces (and one more once it has one,
   up to ``max_context``) and its other form (change or value, same
   context); the best variant replaces it when its form score
   (:meth:`~sgim.chime.scoring.Measures.form_score`) is higher by
   ``context_gain`` (a value model kept early, on few data, gives way to the
   change form once that fits as well: planning needs it).  A context search scores in full the
   ``SCREENED`` candidate contexts that best explain the model's
   leave-one-out residuals (:meth:`~sgim.chime.scoring.Measures.screened`), not all of them.
5. *Discover*: for each observable space Omega_j that changed since the last
   analysis and each controllable C_i (primitives or a controllable space,
   never Omega_j, never closing a cycle of H), the candidate models
   C_i -> Omega_j in both forms (change, value) are scored without context
   (the value form must beat the change form by ``context_gain``: a change
   model generalises to new places, which planning needs; forms are compared
   by their competence before the gates below, so a change form is waited for
   while it has too few data to pass them); below ``keep_competence``, context
   spaces are added one at a time while that helps by ``context_gain`` (or
   reaches the keep threshold).  Then the candidates of
   the analysis are taken best score first, and one is kept when:

   * its competence is >= ``keep_competence``; it explains at least
     ``min_explained`` of the error of the best trivial prediction (no change,
     the mean change, or the mean value) and applies (has all its features
     observed) at ``coverage`` of its output's changes (else it scores 0);
   * its input is no *mirror* of the output and is commandable (both checked
     before any context search): a linear map of the output's change predicts
     the input's change at less than a share ``mirror`` of the input's changes
     (:meth:`~sgim.chime.scoring.Measures.mirrors`: cylinder1_rel = cylinder1 -
     robot mirrors the robot while cylinder 1 stays put, cylinder1_rel_button
     mirrors cylinder1, cylinder1_rel_cylinder2 moves with cylinder 1 at half
     its changes; a hand carrying a pen is no mirror of the pen, it moves alone
     most of the time); and the input's own models predict its change within
     ``COMMAND_TOLERANCE`` of its size on the candidate's test rows at least
     ``commandable`` times as often as on their own data
     (:meth:`~sgim.chime.scoring.Measures.commandable`; cylinder1 <-
     cylinder1_rel is not kept: cylinder1_rel moves there because cylinder 1
     moves, which its model does not say; cylinder2 <- cylinder1 may be, a
     push model being as imprecise where cylinder 1 hits cylinder 2 as
     anywhere);
   * it is new: it explains a share ``novelty`` of its data (test rows) that
     no active model of Omega_j explains, a point being *explained* when the
     model's error there is smaller than that of predicting no change by the
     share ``min_explained``; or it is *better*: its input is a space better
     explained by its own models (share of the trivial error explained) than
     Omega_j is by its models, and its score beats theirs on its data (the
     beaten ones are then dropped: cylinder2 <- robot | cylinder2_rel@start
     replaces cylinder2 <- actions | robot@start);
   * its input is not an *alias*: the same model from another controllable
     space C_k better explained than C_i must not score within
     ``context_gain`` of it on its data (cylinder2 <- cylinder1_rel is the push
     cylinder2 <- robot seen through cylinder1_rel = cylinder1 - robot: the
     robot is what the primitives move, cylinder1_rel also moves with
     cylinder 1).

   A candidate is scored once its pair has ``min_data`` points where input and
   output changed, or, once the store holds more than ``max_data``
   transitions, ``min(min_data, max(min_rare, coverage x its output's
   changes))`` (the button, pressed a few dozen times in 10,000 episodes); a pair already tried is
   tried again once its data have grown by ``retry_growth``.  At most
   ``candidates`` scorings per analysis, pairs taken in an order drawn from
   the model set's generator (the paper: "we only verify for randomly
   selected subspaces").
"""

from __future__ import annotations

from .data import ModelData
from .models import ACTIONS, ModelSpec, test_rows
from .scoring import Measures


class Analysis(Measures):
    """Scores, drops, refines and discovers the models of a :class:`~sgim.chime.modelset.ModelSet`."""

    def __init__(self, models) -> None:
        super().__init__(models)
        self.tried: dict[tuple[str, str], int] = {}
        self.last_row = 0

    def analyse(self, learner, episode: int) -> None:
        ms, store = self.models, self.models.store
        changed = [k for k in ms.spaces if store.changed[k][self.last_row: store.n].any()]
        self.last_row = store.n
        budget = [self.p.candidates]
        ms.forget()
        self._residuals = {}
        for m in ms.active():
            m.data.settle()
            m.competence = self.competence(m.data)
            m.best = max(m.best, m.competence)
            m.history.append((episode, m.competence))
        self._controllability(episode)
        self._drop(learner, episode)
        self._refine(episode, budget)
        self._discover(learner, episode, changed, budget)
        self._residuals = {}

    # ------------------------------------------------------------ lifecycle
    def _controllability(self, episode: int) -> None:
        ms, p = self.models, self.p
        for m in ms.active():
            if m.competence >= p.controllable_competence:
                m.good_since = m.history[-1][0] if m.good_since is None else m.good_since
            else:
                m.good_since = None
            space = m.spec.output
            if space not in ms.controllable and m.good_since is not None and episode - m.good_since >= p.controllable_hold:
                ms.controllable[space] = episode
                ms.event(episode, "controllable", m)

    def _drop(self, learner, episode: int) -> None:
        ms, p = self.models, self.p
        for m in sorted(ms.active(), key=lambda m: m.score(p.context_gain)):
            if m.competence < p.disable_competence or self.competence(m.data, explained=True)[1] < p.min_explained:
                if m.low_since is None:
                    m.low_since = episode
                    m.low_start = m.competence
                if episode - m.low_since >= p.disable_hold and m.competence - m.low_start < p.disable_progress:
                    self._retire(m, episode, "useless")
                    continue
            else:
                m.low_since = None
            others = [o for o in ms.models_of(m.spec.output) if o is not m]
            if others and self.novelty(m.data, others) < p.novelty:
                rows = test_rows(m.data, p.window)
                better = [o for o in others if self.cross(o, rows) > m.score(p.context_gain)]
                if better:
                    self._retire(m, episode, f"beaten by model {better[0].id}")
        for space in list(ms.controllable):
            if not ms.models_of(space):
                del ms.controllable[space]
        for space in list(learner.tasks):
            if not ms.models_of(space):
                learner.remove_task(space)               # the task set shrinks with its last model

    def _retire(self, m, episode: int, reason: str) -> None:
        m.active = False
        self.tried[(m.spec.input, m.spec.output)] = m.data.total
        self.models.event(episode, "dropped", m, reason=reason)

    # ------------------------------------------------------------ refinement
    def with_context(self, starts: list[tuple], budget: list[int], form: bool = False):
        """Greedy context search from the candidates ``starts`` ((spec, competence, data) each): the best variant
        of any of them with one more context space (among the ``SCREENED`` that best explain its residuals, see
        :meth:`screened`), then of that one, while it improves by ``context_gain`` or reaches
        ``keep_competence`` (up to ``max_context``); with ``form``, variants are compared by
        :meth:`form_score` of their competence before the gates (so the change form, which planning needs, is
        waited for while it has too few data to pass them).  Returns (spec, competence, data) or None."""
        ms, p = self.models, self.p

        def rank(spec, comp, data):      # forms by their competence before the gates: a change form is waited for
            return self.form_score(spec, self.competence(data)) if form else comp

        best = None
        current = starts
        while budget[0] > 0 and current and len(current[0][0].context) < p.max_context:
            step = None
            for spec, _, data in current:
                names = [c for c in ms.context_candidates(spec) if ms.acyclic_with(spec.with_context(c))]
                for c in self.screened(data, names):
                    if budget[0] <= 0:
                        break
                    cand = spec.with_context(c)
                    got = self.score(cand, budget)
                    if got is not None and (step is None or rank(cand, *got) > rank(*step)):
                        step = (cand, got[0], got[1])
            now = max(rank(*t) for t in current)
            comp = max(c for _, c, _ in current)
            if step is None or not (rank(*step) >= now + p.context_gain or comp < p.keep_competence <= step[1]):
                break
            best = step
            current = [step]
        return best

    def _refine(self, episode: int, budget: list[int]) -> None:
        ms, p = self.models, self.p
        for m in ms.active():
            if budget[0] <= 0:
                return
            if m.data.total < p.retry_growth * max(m.refined_at, 1):
                continue
            m.refined_at = m.data.total
            variants = []
            other = m.spec.other_form()
            got = self.score(other, budget)
            if got is not None:
                variants.append((other, got[0], got[1]))
            if len(m.spec.context) < p.max_context:
                found = self.with_context([(m.spec, m.competence, m.data)], budget)
                if found is not None:
                    variants.append(found)
            if not variants:
                continue
            spec, comp, data = max(variants, key=lambda t: self.form_score(t[0], t[1]))
            if self.form_score(spec, comp) >= self.form_score(m.spec, m.competence) + p.context_gain:
                m.active = False
                new = ms.add(spec, data, comp, episode, parent=m.id)
                ms.event(episode, "refined", new, replaces=m.id)

    # ------------------------------------------------------------ discovery
    def _pairs(self, changed: list[str]) -> list[tuple[str, str]]:
        ms = self.models
        inputs = [ACTIONS] + [k for k in ms.spaces if k in ms.controllable]
        active = {(m.spec.input, m.spec.output) for m in ms.active()}
        pairs = [(i, j) for j in changed for i in inputs if i != j and (i, j) not in active]
        order = ms.rng.permutation(len(pairs))
        return [pairs[int(t)] for t in order]

    def _candidate(self, i: str, j: str, budget: list[int]):
        """The best candidate model j <- i: (spec, competence, data); None when none could be scored or the pair is
        not worth a model (its input mirrors the output on the pair's data)."""
        scored = []
        for relative in (True, False):
            spec = ModelSpec(i, j, (), relative)
            if self.models.acyclic_with(spec):
                got = self.score(spec, budget)
                if got is not None:
                    scored.append((spec, got[0], got[1]))
        if not scored:
            return None
        if i != ACTIONS and (self.mirrors(i, scored[0][2]) or self.commandable(i, scored[0][2]) < self.p.commandable):
            return None
        best = max(scored, key=lambda t: self.form_score(t[0], self.competence(t[2])))
        if best[1] < self.p.keep_competence and self.p.max_context > 0:
            found = self.with_context(scored, budget, form=True)
            if found is not None:
                best = found
        return best

    def _discover(self, learner, episode: int, changed: list[str], budget: list[int]) -> None:
        p = self.p
        candidates = []
        for i, j in self._pairs(changed):
            if budget[0] <= 0:
                break
            count = self.pair_count(i, j)
            last = self.tried.get((i, j))
            if count < self.needed(j) or (last is not None and count < p.retry_growth * last):
                continue
            self.tried[(i, j)] = count
            found = self._candidate(i, j, budget)
            if found is not None and found[1] >= p.keep_competence:
                candidates.append(found)
        candidates.sort(key=lambda t: -(self.form_score(t[0], t[1]) - p.context_gain * len(t[0].context)))
        explained: dict[str, float] = {}
        for spec, comp, data in candidates:
            if self._keeps(spec, comp, data, explained):
                m = self.models.add(spec, data, comp, episode)
                self.models.event(episode, "discovered", m)
                learner.add_task(spec.output)
                explained.clear()

    def _keeps(self, spec: ModelSpec, comp: float, data: ModelData, explained: dict) -> bool:
        """Whether a scored candidate is kept (see the module docstring): acyclic, new or better, not an alias."""
        ms, p = self.models, self.p
        i, j = spec.input, spec.output
        if not ms.acyclic_with(spec):
            return False

        def known(k: str) -> float:
            if k not in explained:
                explained[k] = self.explained(k)
            return explained[k]

        score = comp - p.context_gain * len(spec.context)
        rows = test_rows(data, p.window)
        others = ms.models_of(j)
        if others and self.novelty(data, others) < p.novelty:
            better = i != ACTIONS and known(i) > known(j) and all(score > self.cross(o, rows) for o in others)
            if not better:
                return False
        if i == ACTIONS:
            return True
        for k in ms.controllable:
            if k not in (i, j) and known(k) > known(i):
                twin = ModelData(ModelSpec(k, j, spec.context, spec.relative), p.max_data).refresh(ms.store)
                if len(twin) > 1 and self.cross(_Scored(twin), rows) >= score - p.context_gain:
                    return False
        return True


class _Scored:
    """A candidate's data seen as a model (for :meth:`Analysis.cross`)."""

    def __init__(self, data: ModelData) -> None:
        self.data, self.spec = data, data.spec
