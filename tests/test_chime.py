"""CHIME: model discovery on a toy of known hierarchy, no cycles, refinement by a context, planning over two
pushes, closed-loop episodes, bad configuration, determinism, the run folder."""

import dataclasses
import functools
import json

import numpy as np
import pytest

from sgim import make_env, make_learner
from sgim.chime import ModelSpec, Planner, model_competence
from sgim.chime.data import ModelData
from sgim.cli import app
from sgim.competence import normalised_distance
from sgim.config import ConfigError
from toy_env import Chain

FAST = {"chime.analyse_every": 10, "chime.controllable_hold": 40, "chime.min_data": 20}


def active(learner):
    return {(m.spec.output, m.spec.input, m.spec.context) for m in learner.models.models if m.active}


@pytest.fixture(scope="module")
def chain():
    """CHIME on the chain toy without contexts, 130 episodes (shared: tests only read it)."""
    return make_learner("chime", Chain(), seed=0, overrides={**FAST, "chime.max_context": 0}).run(130)


def test_model_competence_is_the_chime_formula():
    e = np.array([0.0, 0.035, 0.06, 0.5, 2.0])
    c = model_competence(e, 20.0)
    np.testing.assert_allclose(c, np.clip((1 - e ** 2) / np.exp(20 * e), 0, 1))
    assert c[0] == 1.0 and c[1] == pytest.approx(0.5, abs=0.01) and c[2] == pytest.approx(0.3, abs=0.01)
    assert c[-1] == 0.0 and np.all(np.diff(c) <= 0)


def test_discovers_the_chain_a_then_b_from_a_and_no_model_of_noise(chain):
    learner = chain
    assert active(learner) == {("a", "actions", ()), ("b", "a", ())}
    events = learner.models.events
    first = {(e["output"], e["inputs"][0], e["event"]): e["episode"] for e in reversed(events)}
    assert first[("a", "actions", "discovered")] < first[("a", "actions", "controllable")] <= first[("b", "a", "discovered")]
    assert not any(e["output"] == "noise" for e in events if e["event"] != "dropped")
    assert learner.tasks == ["a", "b"]                     # each kept model made its output a task


def test_with_contexts_the_hierarchy_still_puts_b_on_a_and_never_cycles():
    learner = make_learner("chime", Chain(), seed=0, overrides=FAST).run(100)
    models = learner.models
    assert ("b", "a") in models.edges()                     # b <- a, or b <- actions in the context a@start
    assert not any(m.spec.output == "noise" for m in models.models if m.active)
    assert not models.acyclic_with(ModelSpec("b", "a"))      # a <- b would close a cycle: never a candidate
    assert models.acyclic_with(ModelSpec("actions", "noise"))


def test_refinement_adds_the_context_when_the_data_contradict():
    """After reset 50 the context ``mode`` flips the sign of a's gain half of the time: a <- actions is
    contradicted, and refinement adds ``mode``."""
    learner = make_learner("chime", Chain(switch=50), seed=0,
                           overrides={**FAST, "chime.max_context": 1}).run(110)
    refined = [e for e in learner.models.events if e["event"] == "refined" and e["output"] == "a"]
    assert refined and refined[0]["context"] == ["mode"] and refined[0]["episode"] > 50
    (a,) = [m for m in learner.models.models if m.active and m.spec.output == "a"]
    assert a.spec.context == ("mode",) and a.competence > 0.9


def test_refinement_gives_a_value_model_the_change_form_when_that_fits_better():
    """a's value depends on where a was (it accumulates the pushes): put a value model of a <- actions in place
    of the change one, and refinement (no context allowed) gives it back the change form once its data grow."""
    learner = make_learner("chime", Chain(), seed=0, overrides={**FAST, "chime.max_context": 0}).run(130)
    models = learner.models
    (a,) = [m for m in models.active() if m.spec.output == "a"]
    assert a.spec.relative
    a.active = False
    value = ModelData(a.spec.other_form(), models.params.max_data).refresh(models.store)
    kept = models.add(a.spec.other_form(), value, a.competence, learner.episode)
    kept.refined_at = value.total
    learner.run(200)
    refined = [e for e in models.events if e["event"] == "refined" and e["replaces"] == kept.id]
    assert refined and refined[0]["form"] == "change" and refined[0]["inputs"] == ["actions"]
    (now,) = [m for m in models.active() if m.spec.output == "a"]
    assert now.spec == a.spec and now.competence > 0.9


def test_planning_chains_steps_to_a_goal_two_primitives_away(chain):
    learner = chain
    env = Chain()
    context = env.reset(seed=5)
    goal = np.clip(env.a + np.array([0.17, -0.17]), 0, 1)
    actions, obs = learner.exploit_means("a", goal[None])[0].run(env, context)
    assert 2 <= len(actions) <= 3     # two steps at least (one moves 0.1 per axis); a short correction allowed
    assert float(normalised_distance(env.outcome_spaces["a"], goal, obs.outcomes["a"])) < 0.02


@functools.lru_cache(maxsize=None)
def _scripted_pushes(n=1200, seed=0):
    """A CHIME model set on Setup3 from scripted data: the robot placed 45..100 u from cylinder 1 (2 of 3
    primitives) or anywhere, one random primitive each; models robot <- actions | robot@start, cylinder1_rel
    <- actions | robot@start and cylinder1 <- robot | cylinder1_rel@start, all controllable (shared: tests
    only read it)."""
    learner = make_learner("chime", "mobile-push", seed=seed)
    models, env = learner.models, learner.env
    rng = np.random.default_rng(seed)
    for i in range(n):
        context = env.reset()
        if i % 3:
            c, angle = env.world.cylinders[0], rng.uniform(0, 2 * np.pi)
            env.world.robot = np.clip(c + rng.uniform(45, 100) * np.array([np.cos(angle), np.sin(angle)]), 21, 379)
            env.start, env._start_outcomes = env.world.copy(), env._outcomes(env.world)
            context = env.context()
        models.actuator(env, context, 1, i).act(env.action_space.sample(rng))
    for spec in (ModelSpec("actions", "robot", ("robot@start",)), ModelSpec("actions", "cylinder1_rel", ("robot@start",)),
                 ModelSpec("robot", "cylinder1", ("cylinder1_rel@start",))):
        data = ModelData(spec, 3000).refresh(models.store)
        models.add(spec, data, models.analysis.competence(data), 0)
        models.controllable[spec.output] = 0
    return models


def test_planning_pushes_an_object_to_a_goal_two_pushes_away():
    """Cylinder 1 in the open at (100, 200), the robot at (50, 260), the goal 200 u to the right (a push moves
    it about 60 to 100 u): the planner goes behind the cylinder (its context), pushes, and pushes again."""
    models = _scripted_pushes()
    env = make_env("mobile-push")
    env.reset(seed=0)
    w = env.world
    w.robot, w.cylinders, w.obstacles = np.array([50.0, 260.0]), np.array([[100.0, 200.0], [360.0, 380.0]]), np.array([[360.0, 40.0]])
    env.start, env._start_outcomes = w.copy(), env._outcomes(w)
    goal = np.array([300.0, 200.0])
    act = models.actuator(env, env.context(), 12, None)
    Planner(models).reach(act, "cylinder1", goal)
    actions, obs = act.result()
    space = env.outcome_spaces["cylinder1"]
    assert float(normalised_distance(space, goal, obs.outcomes["cylinder1"])) < 0.15       # from 0.5
    replay = make_env("mobile-push")
    replay.reset(seed=0)
    replay.world, pushes = w.copy(), 0
    for a in actions:
        before = replay.world.cylinders[0].copy()
        replay.execute(a[None])
        pushes += np.linalg.norm(replay.world.cylinders[0] - before) > 2.0
    assert pushes >= 2


@pytest.mark.parametrize("name", ["arm-pen-joysticks", "arm-sounds", "mobile-push"])
def test_step_by_step_execution_equals_the_compound_action(name):
    """The closed-loop executor runs a compound action one primitive at a time: the env contract
    ("execute from the current state") makes that the same episode."""
    rng = np.random.default_rng(1)
    for t in range(4):
        one, two = make_env(name), make_env(name)
        actions = one.demonstrate(list(one.outcome_spaces)[t + 1], rng)
        one.reset(seed=t), two.reset(seed=t)
        whole = one.execute(actions)
        for a in actions:
            last = two.execute(a[None])
        for k in whole.outcomes:
            np.testing.assert_allclose(whole.outcomes[k], last.outcomes[k], equal_nan=True)
            assert whole.changed[k] == last.changed[k]


def test_a_closed_loop_episode_is_recorded_whole_and_every_primitive_is_a_transition(chain):
    m, n = chain.memory, chain.memory.n
    assert n == 130 and chain.models.store.n == int(m.n_primitives[:n].sum())
    assert set(m.strategy_names) == {"action_space_exploration", "outcome_space_exploration"}
    goal_babbling = m.strategy[:n] == m.strategy_names.index("outcome_space_exploration")
    has_task = m.task[:n] >= 0        # chosen in a task's region: every episode once a task is discovered
    first = int(np.argmax(has_task))
    assert goal_babbling.any() and has_task[first:].all() and not has_task[:first].any()
    assert first > 0 and not goal_babbling[:first].any()   # before: random primitives, the only strategy
    assert (m.n_primitives[:n][goal_babbling] > 1).any()          # plans of several primitives, one episode each


def test_exploit_answers_every_space_none_without_a_model(chain):
    learner = chain
    goals = np.full((3, 1), 0.5)
    assert learner.exploit_means("noise", goals) == [None, None, None]
    assert learner.exploit("noise", goals) == [None, None, None]
    means = learner.exploit_means("a", np.full((3, 2), 0.5))
    assert len(means) == 3 and all(m is not None and m.run is not None for m in means)
    actions = learner.exploit("a", np.array([[0.2, 0.8], [0.9, 0.1]]))
    assert all(a is not None and a.shape[1] == 2 for a in actions)


@pytest.mark.parametrize("key,value,message", [
    ("chime.keep_competence", 1.5, "chime.keep_competence must be in [0, 1]"),
    ("chime.disable_progress", -0.1, "chime.disable_progress must be in [0, 1]"),
    ("chime.max_plan_length", 0, "chime.max_plan_length must be in [1, 100]"),
    ("chime.max_plan_length", 20, r"chime.max_plan_length \(20\) must be <= explore.max_primitives"),
    ("chime.analyse_every", 0, "chime.analyse_every must be >= 1"),
    ("chime.observables", ["a", "wheels"], "chime.observables: unknown observable 'wheels'; observables: a, b, noise"),
    ("chime.observables", "a", "chime.observables: expected a list of names"),
])
def test_bad_configuration_is_one_line_naming_the_key(key, value, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")) as e:
        make_learner("chime", Chain(), seed=0, overrides={key: value})
    assert "\n" not in str(e.value)


def test_observables_restrict_what_chime_models():
    learner = make_learner("chime", Chain(), seed=0,
                           overrides={**FAST, "chime.max_context": 0, "chime.observables": ["a"]}).run(130)
    outputs = {m.spec.output for m in learner.models.models}
    inputs = {m.spec.input for m in learner.models.models}
    assert outputs == {"a"} and "b" not in inputs


def test_same_seed_same_models_and_episodes():
    runs = [make_learner("chime", Chain(), seed=s, overrides=FAST).run(70) for s in (4, 4, 5)]
    assert runs[0].models.events == runs[1].models.events
    n = runs[0].memory.n
    assert np.array_equal(runs[0].memory.actions[:n], runs[1].memory.actions[:n])
    assert not np.array_equal(runs[0].memory.actions[:n], runs[2].memory.actions[:n])


def test_cli_run_writes_discovered_models_and_figures(tmp_path):
    from typer.testing import CliRunner

    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "--env", "mobile-push", "--algo", "chime", "--episodes", "150",
                                      "--eval-every", "150", "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    events = summary["discovered_models"]
    assert events and {"episode", "inputs", "output", "context", "competence", "event"} <= set(events[0])
    assert any(e["output"] == "robot" and e["event"] == "discovered" for e in events)
    assert (out / "chime_hierarchy.png").stat().st_size > 0 and (out / "chime_timeline.png").stat().st_size > 0
    # the trained learner's closed-loop plan for a robot goal, drawn from its checkpoint
    png = tmp_path / "plan.png"
    result = CliRunner().invoke(app, ["render", "--run", str(out), "--goal-space", "robot", "--goal", "100,300",
                                      "--out", str(png)])
    assert result.exit_code == 0, result.output
    assert png.stat().st_size > 0
    # the report shows the discovered models
    result = CliRunner().invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 0, result.output
    page = (tmp_path / "report" / "index.html").read_text()
    assert "Discovered models (CHIME, SGIM-SAHT)" in page and 'id="fig-chime-hierarchy-mobile-push-chime"' in page


@pytest.mark.parametrize("name", ["arm-pen-joysticks", "arm-sounds"])
def test_on_setup1_and_setup2_the_hand_is_found_first_from_the_primitives(name):
    """CHIME runs unchanged on the arm environments and models their bottom level, hand <- actions (episode 185-260
    in every seed of benchmarks/results/chime_setups12.md), before anything else."""
    learner = make_learner("chime", name, seed=0).run(300)
    found = [e for e in learner.models.events if e["event"] == "discovered"]
    assert found and found[0]["output"] == "hand" and found[0]["inputs"] == ["actions"]
    assert "hand" in learner.tasks


def test_the_parameters_are_the_chime_keys():
    from sgim.algorithms import resolve_config
    from sgim.chime import Params
    from sgim.config import PARAMETERS

    keys = {k[len("chime."):] for k in PARAMETERS if k.startswith("chime.")}
    assert keys | {"gamma"} == {f.name for f in dataclasses.fields(Params)}
    config = resolve_config("mobile-push", "chime", {"chime.subgoal_steps": 4})
    p = Params.from_config(config)
    assert p.gamma == config["competence.gamma"] and p.subgoal_steps == 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.slope = 1.0


def test_model_data_keep_the_newest_and_the_changed_points_and_find_exact_neighbours():
    models = _scripted_pushes()
    store = models.store
    data = ModelData(ModelSpec("robot", "cylinder1", ("cylinder1_rel@start",)), 300).refresh(store)
    changed_rows = np.flatnonzero(store.changed["cylinder1"][: store.n] & store.changed["robot"][: store.n])
    moved_rows = np.flatnonzero(store.changed["robot"][: store.n])
    assert set(moved_rows[-300:]) <= set(data.rows) and set(changed_rows[-300:]) <= set(data.rows)
    assert len(data.rows) <= len(set(moved_rows[-300:]) | set(changed_rows[-300:])) + 30      # trimmed by a tenth
    X = data.X
    q = X[:7] + 0.01
    nn = data.neighbours(q, 5, exclude=data.rows[:7])
    d = np.linalg.norm(X[None, :, :] - q[:, None, :], axis=2)
    d[np.arange(7), np.arange(7)] = np.inf                                   # each query's own point left out
    np.testing.assert_allclose(np.take_along_axis(d, nn, axis=1), np.sort(d, axis=1)[:, :5])


def test_mirror_inputs_are_views_of_the_output_and_a_carried_object_is_not():
    models = _scripted_pushes()
    a = models.analysis

    def data(i, j, ctx=()):
        return ModelData(ModelSpec(i, j, ctx), 3000).refresh(models.store)

    assert a.mirrors("robot", data("robot", "cylinder1_rel"))                # cylinder1_rel = cylinder1 - robot
    assert a.mirrors("cylinder1_rel", data("cylinder1_rel", "robot"))
    assert a.mirrors("cylinder1_rel_button", data("cylinder1_rel_button", "cylinder1"))
    assert not a.mirrors("robot", data("robot", "cylinder1", ("cylinder1_rel@start",)))   # the robot moves alone too


def test_an_input_is_commandable_where_the_output_moves_relative_to_how_well_it_is_commanded_anywhere():
    """cylinder1_rel moves where cylinder 1 moves because cylinder 1 does: its model, which commands it at most
    rows, commands it there at a fraction of that.  Cylinder 1's push model predicts its change within half
    its size at few rows anywhere (a push is a kick): where cylinder1_rel moves it does as well as anywhere,
    so cylinder 1 is commandable there, which a threshold on the share itself would refuse."""
    from sgim.chime.models import test_rows
    from sgim.chime.params import COMMAND_TOLERANCE

    models = _scripted_pushes()
    a = models.analysis

    def data(i, j, ctx=()):
        return ModelData(ModelSpec(i, j, ctx), 3000).refresh(models.store)

    def share(i, rows):
        store, sp = models.store, models.spaces[i]
        size = np.linalg.norm((store.after[i][rows] - store.before[i][rows]) / sp.range, axis=1)
        ok = [a.errors(o.data, rows) <= COMMAND_TOLERANCE * size for o in models.models_of(i)]
        return float(np.logical_or.reduce(ok).mean())

    for i, j, ok in (("cylinder1_rel", "cylinder1", False), ("robot", "cylinder1", True), ("cylinder1", "cylinder1_rel", True)):
        d, (own,) = data(i, j), [test_rows(o.data, a.p.window) for o in models.models_of(i)]
        assert a.commandable(i, d) == pytest.approx(share(i, test_rows(d, a.p.window)) / share(i, own))
        assert (a.commandable(i, d) >= a.p.commandable) == ok, (i, j)
    anywhere = share("cylinder1", test_rows(models.models_of("cylinder1")[0].data, a.p.window))
    assert anywhere < a.p.commandable                                        # imprecise, still commandable


def test_an_alias_input_loses_to_the_better_controlled_one():
    """cylinder1 <- cylinder2_rel | cylinder1_rel@start is the push cylinder1 <- robot seen through cylinder2_rel =
    cylinder2 - robot: the robot, better explained by the primitives, fits as well, so it is not kept."""
    models = _scripted_pushes()
    spec = ModelSpec("actions", "cylinder2_rel", ("robot@start",))
    data = ModelData(spec, 3000).refresh(models.store)
    m = models.add(spec, data, models.analysis.competence(data), 0)
    models.controllable["cylinder2_rel"] = 0
    push = [x for x in models.active() if x.spec.output == "cylinder1"][0]
    try:
        push.active = False
        a = models.analysis
        alias = a.score(ModelSpec("cylinder2_rel", "cylinder1", ("cylinder1_rel@start",)), [1])
        robot = a.score(ModelSpec("robot", "cylinder1", ("cylinder1_rel@start",)), [1])
        assert a.explained("robot") > a.explained("cylinder2_rel")
        assert not a._keeps(ModelSpec("cylinder2_rel", "cylinder1", ("cylinder1_rel@start",)), *alias, {})
        assert a._keeps(ModelSpec("robot", "cylinder1", ("cylinder1_rel@start",)), *robot, {})
    finally:
        push.active = True
        m.active = False
        del models.controllable["cylinder2_rel"]
        models.models.remove(m)


def test_a_rare_output_is_scored_from_fewer_points_once_the_store_is_large():
    models = _scripted_pushes()
    a, p = models.analysis, models.params
    store = models.store
    presses = int(np.count_nonzero(store.changed["button"][: store.n]))
    assert presses < p.min_data and store.n <= p.max_data and a.needed("button") == p.min_data
    try:
        models.params = dataclasses.replace(p, max_data=store.n - 1)            # more transitions than a window
        assert a.needed("button") == max(p.min_rare, p.coverage * presses)
        assert a.needed("robot") == p.min_data                                   # a common output: min_data
    finally:
        models.params = p


def test_the_need_of_a_rare_output_does_not_jump_where_its_changes_reach_min_data():
    """An output's need grows with its changes up to min_data: one change more than min_data does not double it
    (the button at 61 changes used to need 50 points where a cylinder moved too, at 49 changes 25)."""
    models = _scripted_pushes()
    a, p = models.analysis, models.params
    store = models.store
    presses = int(np.count_nonzero(store.changed["button"][: store.n]))
    assert presses >= 4
    try:
        needs = []
        for min_data in (presses + 1, presses, presses - 1):                # rare, then just not rare
            models.params = dataclasses.replace(p, max_data=store.n - 1, min_data=min_data, min_rare=1)
            needs.append(a.needed("button"))
        assert needs == [p.coverage * presses] * 3
    finally:
        models.params = p


def test_a_step_predicting_no_progress_does_not_hide_one_that_does():
    """Cylinder 1 far from its goal and the robot not behind it: the direct step predicts (almost) no progress
    and scores best (one step), the step through a context (get behind it first) predicts progress; the
    planner is given the latter, and the plan moves the cylinder towards the goal."""
    from sgim.chime import inverse

    models = _scripted_pushes()
    env = make_env("mobile-push")
    env.reset(seed=49)
    act = models.actuator(env, env.context(), 10, None)
    push = [x for x in models.active() if x.spec.output == "cylinder1"][0]
    goal, tol = np.array([300.0, 300.0]), models.params.reach_tolerance
    space = env.outcome_spaces["cylinder1"]
    s, y, targets, (d_now,) = inverse._wanted(models, push, act.state, act.context, goal[None])
    assert d_now == pytest.approx(float(normalised_distance(space, goal, act.state["cylinder1"])))
    direct = inverse._direct(models, push, s, y, targets)[0]
    assert d_now - tol <= direct.predicted < d_now - 1e-6                        # no progress worth a step
    assert inverse.propose(models, push, act.state, act.context, goal).score == direct.score   # the best-scored
    best = Planner(models).best_proposal("cylinder1", act, goal, d_now - tol)
    assert best is not None and best.context_goal and best.predicted < d_now - tol
    Planner(models).reach(act, "cylinder1", goal)
    assert float(normalised_distance(space, goal, act.state["cylinder1"])) < d_now - tol


def test_a_detour_without_waypoints_keeps_the_straight_step(monkeypatch):
    """A protected space predicted to move, but no position to go around from (the output has no value now):
    the straight step is kept (it used to be compared with a phantom row and raise IndexError)."""
    from sgim.chime.inverse import Proposal

    models = _scripted_pushes()
    env = make_env("mobile-push")
    env.reset(seed=0)
    act = models.actuator(env, env.context(), 10, None)
    act.state = {**act.state, "cylinder1_rel": np.full(2, np.nan)}
    planner = Planner(models)
    monkeypatch.setattr(planner, "_disturbance", lambda act, actions, protect, tolerance=None: np.ones(len(actions)))
    model = [m for m in models.active() if m.spec.output == "cylinder1_rel"][0]
    a = env.action_space.sample(np.random.default_rng(1))
    prop = Proposal(model, 0.1, 0.1, env.action_space.normalise(a))
    assert np.array_equal(planner.detour(act, prop, "cylinder1_rel", np.zeros(2), a, ("cylinder1",)), a)


def test_the_context_screen_counts_rows_without_a_value_as_unexplained(monkeypatch):
    """A context with a value at a fifth of the rows, where it explains the residuals exactly, is screened
    after one that explains them everywhere (it used to rank first: its missing rows were left out of what
    it failed to explain)."""
    from sgim.chime import scoring

    rng = np.random.default_rng(0)
    n = 120
    everywhere = rng.uniform(size=(n, 1))
    few = rng.uniform(size=(n, 1))
    few[n // 5:] = np.nan
    r = np.where(np.isfinite(few), few, everywhere)          # few explains its rows, everywhere all but those
    r = r + 0.01 * rng.normal(size=(n, 1))
    columns = {"everywhere": everywhere, "few": few, "noise1": rng.uniform(size=(n, 1)),
               "noise2": rng.uniform(size=(n, 1))}
    models = make_learner("chime", Chain(), seed=0, overrides=FAST).models
    measures = scoring.Measures(models)
    monkeypatch.setattr(scoring, "test_rows", lambda data, window: np.arange(n))
    monkeypatch.setattr(scoring, "context_value", lambda store, name, rows: columns[name][rows])
    monkeypatch.setattr(measures, "residuals", lambda data: r)
    assert measures.screened(None, ["few", "noise1", "everywhere", "noise2"])[0] == "everywhere"


def test_a_context_the_plan_failed_to_reach_is_not_proposed_again():
    from sgim.chime.inverse import propose

    models = _scripted_pushes()
    env = make_env("mobile-push")
    env.reset(seed=0)
    act = models.actuator(env, env.context(), 10, None)
    push = [x for x in models.active() if x.spec.output == "cylinder1"][0]
    goal = np.clip(act.state["cylinder1"] + [150.0, 0.0], 30, 370)
    first = propose(models, push, act.state, act.context, goal)
    assert first is not None and first.context_goal
    again = propose(models, push, act.state, act.context, goal, failed={(push.id, first.source)})
    assert again is None or again.source != first.source


def test_refinement_is_tried_for_a_model_that_is_not_weak():
    """robot <- actions is above controllable_competence before it gets robot@start (the walls): refinement
    no longer waits for a weak model."""
    learner = make_learner("chime", "mobile-push", seed=1).run(150)
    refined = [e for e in learner.models.events if e["event"] == "refined" and e["output"] == "robot"]
    assert refined and "robot@start" in refined[0]["context"]
    parent = [m for m in learner.models.models if m.id == refined[0]["model"]][0].parent
    before = [m for m in learner.models.models if m.id == parent][0]
    assert max(c for _, c in before.history) >= learner.models.params.controllable_competence


def test_the_task_set_shrinks_when_its_last_model_is_dropped():
    """The tasks are the outputs of the active models: a space whose models are all dropped leaves the task
    set (no goal of it is chosen, it is no subgoal space) until a model of it is discovered again."""
    learner = make_learner("chime", Chain(), seed=0, overrides={**FAST, "chime.max_context": 0}).run(130)
    assert sorted(learner.tasks) == sorted({m.spec.output for m in learner.models.active()})
    gone = learner.tasks[-1]
    for m in learner.models.models_of(gone):
        learner.models.analysis._retire(m, learner.episode, "test")
    learner.models.analysis._drop(learner, learner.episode)
    assert gone not in learner.tasks and (gone, "outcome_space_exploration") not in learner.interest.pairs
    start = learner.memory.n
    learner.run(20)
    code = learner.memory.names.index(gone)
    back = [e["episode"] for e in learner.models.events if e["output"] == gone and e["event"] == "discovered"
            and e["episode"] >= start]
    chosen = learner.memory.task[start: learner.memory.n] == code
    assert not chosen[: (back[0] - start + 1) if back else None].any()
