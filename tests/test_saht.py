"""SGIM-SAHT: the unified learner runs on the three setups, every primitive of every strategy is a transition
of the models, procedures reach their subgoals closed loop, a successful plan becomes a procedure, one
exploitation chooser, the merged H, and a checkpoint that resumes identically."""

import json

import numpy as np
import pytest

from sgim import evaluate, make_learner
from sgim.chime import UnifiedTasks
from sgim.competence import normalised_distance
from sgim.spaces import Procedure
from sgim.store import checkpoint as ck
from sgim.strategies import Attempt
from test_checkpoint import assert_same_learner, assert_same_run, assert_same_structure, killed_after_first_checkpoint, sgim
from toy_env import Chain

FAST = {"chime.analyse_every": 10, "chime.controllable_hold": 40, "chime.min_data": 20}
FEW = {f"teacher.{n}_teacher.demos": 5 for n in ("hand", "pen", "joystick", "drawing", "character")}


@pytest.fixture(scope="module")
def chain():
    """sgim-saht on the chain toy (a <- primitives, b <- a), 200 episodes (shared: tests only read it)."""
    return make_learner("sgim-saht", Chain(), seed=0, overrides={**FAST, "chime.max_context": 0}).run(200)


def transitions_are_primitives(learner):
    m, n = learner.memory, learner.memory.n
    return learner.models.store.n == int(m.n_primitives[:n].sum())


def test_tasks_emerge_and_every_primitive_of_every_strategy_is_a_transition(chain):
    learner = chain
    m, n = learner.memory, learner.memory.n
    assert isinstance(learner.models, UnifiedTasks)
    assert learner.tasks == list(dict.fromkeys(e["output"] for e in learner.models.events if e["event"] == "discovered"))
    assert set(learner.tasks) == {"a", "b"}
    used = {m.strategy_names[c] for c in np.unique(m.strategy[:n])}
    assert used == {"action_space_exploration", "outcome_space_exploration", "procedure_babbling"}
    assert (m.procedure_spaces[:n, 0] >= 0).any()
    assert transitions_are_primitives(learner)                               # procedures included


@pytest.fixture(scope="module")
def setup1():
    """sgim-saht on Setup1, 300 episodes (shared: tests only read it)."""
    return make_learner("sgim-saht", "arm-pen-joysticks", seed=2, overrides=FEW).run(300)


def test_on_setup1_teachers_are_asked_and_their_primitives_are_transitions(setup1):
    learner = setup1
    m, n = learner.memory, learner.memory.n
    assert learner.tasks and learner.tasks[0] == "hand"
    assert (m.teacher[:n] >= 0).any()
    assert all(learner.strategies[f"mimic_action:{t}"].applies_to("hand") == (t == "hand_teacher")
               for t in m.teacher_names if f"mimic_action:{t}" in learner.strategies)
    assert transitions_are_primitives(learner)                               # mimicry included


@pytest.mark.parametrize("env", ["arm-sounds", "mobile-push"])
def test_it_runs_on_the_other_setups(env):
    learner = make_learner("sgim-saht", env, seed=1, overrides=FAST).run(40)
    m = learner.memory
    assert m.n == 40 and transitions_are_primitives(learner)
    assert learner.tasks or env == "arm-sounds"
    goals = {k: s.sample(np.random.default_rng(0), 2) for k, s in learner.env.outcome_spaces.items()}
    for task, g in goals.items():
        assert len(learner.exploit_means(task, g)) == 2


def test_teachers_only_where_the_env_has_them():
    assert not any(s.teacher for s in make_learner("sgim-saht", "mobile-push", seed=0).strategies.values())
    kinds = {s.kind for s in make_learner("sgim-saht", "arm-sounds", seed=0).strategies.values()}
    assert {"mimic_action", "emulate_procedure", "procedure_babbling"} <= kinds


def test_a_procedure_reaches_its_subgoals_through_the_planner_from_where_the_robot_is(chain):
    learner = ck.decode(*ck.encode(chain))            # a copy: this test acts in its world
    models = learner.models
    assert models.models_of("a")
    space = learner.env.outcome_spaces["a"]
    context = learner.env.reset()
    start = space.normalise(learner.env.observe().outcomes["a"])
    goals = tuple(space.denormalise(np.clip(start + d, 0, 1)) for d in ([0.08, 0.0], [0.08, 0.08]))
    p = learner.env.action_space.dim
    wrong = np.zeros((2, p))                       # recorded means that move the point to the corner
    attempt = Attempt(wrong, procedure=Procedure(("a", "a"), goals), means=(None, None))
    rows = models.store.n
    actions, obs = models.execute(learner, attempt, context)
    assert models.store.n - rows == len(actions) >= 2
    assert attempt.means == (None, None)           # both reached by the planner: no recorded means credited
    learner.env.reset()
    learner.env.set_state(ck.decode(*ck.encode(chain)).env.get_state())
    learner.env.reset()
    replayed = learner.env.execute(wrong)
    assert (normalised_distance(space, goals[1], obs.outcomes["a"])
            < normalised_distance(space, goals[1], replayed.outcomes["a"]))


def test_without_a_model_of_the_subgoal_its_recorded_means_are_resolved_then_and_replayed(chain):
    learner = ck.decode(*ck.encode(chain))
    assert not learner.models.models_of("noise")
    space = learner.env.outcome_spaces["noise"]
    goal = space.denormalise(np.full(space.dim, 0.5))
    budget = learner.max_primitives
    first = learner.resolver.resolve("noise", np.full(space.dim, 0.5), budget - 1)
    second = learner.resolver.resolve("noise", np.full(space.dim, 0.5), budget - len(first.actions))
    attempt = Attempt(np.zeros((0, 2)), procedure=Procedure(("noise", "noise"), (goal, goal)),
                      info={"rng": np.random.default_rng(3)})
    actions, _ = learner.models.execute(learner, attempt, learner.env.reset())
    assert np.array_equal(actions, np.concatenate([first.actions, second.actions]))
    assert attempt.means == (first.source, second.source)


def test_a_procedure_strategy_leaves_the_resolution_to_the_closed_loop_execution(chain):
    learner = ck.decode(*ck.encode(chain))
    strategy = learner.strategies["procedure_babbling"]
    attempt = strategy.attempt(learner, "b", np.full(learner.env.outcome_spaces["b"].dim, 0.5), learner.rng_explore)
    assert attempt.procedure is not None and attempt.means is None and len(attempt.actions) == 0
    actions, _ = learner.models.execute(learner, attempt, learner.env.reset())
    assert 1 <= len(actions) <= learner.max_primitives and len(attempt.means) == len(attempt.procedure)


def test_a_plan_better_than_anything_known_is_kept_as_a_procedure(chain):
    m, n = chain.memory, chain.memory.n
    plan = m.strategy[:n] == m.strategy_names.index("outcome_space_exploration")
    kept = plan & (m.procedure_spaces[:n, 0] >= 0)
    assert kept.any()
    for i in np.flatnonzero(kept):
        proc = m.procedure(int(i))
        task = m.names[m.task[i]]
        assert len(set(proc.spaces)) == 1 and proc.spaces[0] != task
        assert m.n_primitives[i] >= len(proc)
        assert np.allclose(proc.goals[-1], m.outcomes[proc.spaces[0]][i])   # the last subgoal: where the plan ended


def test_every_plan_through_a_model_counts_in_h_whether_or_not_it_is_kept(chain, monkeypatch):
    """H's evidence for (C, .., C) is every plan's competence, not only the kept (successful) plans'."""
    learner = ck.decode(*ck.encode(chain))
    attempts, updates = [], []
    execute, update = learner.task_set.execute, learner.hierarchy.update

    def spy_execute(lrn, attempt, context):
        attempts.append(attempt)
        return execute(lrn, attempt, context)

    def spy_update(task, others, spaces, competence):
        updates.append((attempts[-1], tuple(spaces), competence))
        update(task, others, spaces, competence)

    monkeypatch.setattr(learner.task_set, "execute", spy_execute)
    monkeypatch.setattr(learner.hierarchy, "update", spy_update)
    for _ in range(150):
        learner.step()
    plans = [a for a in attempts if "plan" in a.info and a.decomposition is not None]
    failed = [a for a in plans if a.procedure is None]
    assert failed and len(plans) > len(failed)                   # plans kept and plans not kept
    counted = {id(a): spaces for a, spaces, _ in updates}
    assert all(counted.get(id(a)) == a.decomposition == ("a",) * learner.memory.procedure_length for a in plans)
    assert all(c < 1.0 for a, _, c in updates if a.procedure is None)


def chooser_decisions(learner, task, goals):
    """Per goal: (replayed, the least costly recorded candidate, the recorded episode or a recorded prefix,
    that started from the reset state (None without one), plan cost)."""
    goals_u = learner.env.outcome_spaces[task].normalise(goals)
    recorded = learner.resolver.best_actions(task, goals_u, learner.max_primitives)
    prefixes = learner.models.prefix_means(task, goals_u, learner.k, learner.max_primitives)
    env = learner.env.clone()
    env.set_state(learner.env.get_state())
    context = env.reset()
    state = env.observe().outcomes
    out = []
    for r, more, c in zip(recorded, prefixes, learner.exploit_means(task, goals)):
        here = [m for m in ([] if r is None else [r]) + more if learner.models.same_start(m.source, state)]
        best = min(here, key=lambda m: m.cost, default=None)
        out.append((c.source is not None, best, c.run.plan_cost(env, context)))
        if c.source is not None:
            assert (c.source, c.cost, len(c.actions)) == (best.source, best.cost, len(best.actions))
    return out


def test_the_chooser_replays_a_recorded_means_only_from_its_start_and_when_no_dearer(chain, setup1):
    for learner, task in ((chain, "b"), (setup1, "hand")):
        goals = learner.env.outcome_spaces[task].sample(np.random.default_rng(1), 8)
        for replayed, best, plan in chooser_decisions(learner, task, goals):
            assert replayed == (best is not None and best.cost <= plan)
            d, n = learner.models.plan_record(learner, task)
            # a plan is judged in a replay's units: the record's distance penalised by its length
            assert d > 0 and n >= 1 and plan >= d * learner.gamma ** n
    # the chain's point is drawn anew at every reset: no recorded means is replayed from elsewhere; Setup1's
    # arm always starts folded: its recorded means are replayed where they cost less
    assert not any(best for _, best, _ in chooser_decisions(chain, "b", np.full((4, 2), 0.5)))
    decisions = chooser_decisions(setup1, "hand", setup1.env.outcome_spaces["hand"].sample(np.random.default_rng(2), 8))
    assert all(best is not None for _, best, _ in decisions) and any(replayed for replayed, *_ in decisions)


def test_a_recorded_prefix_replayed_from_its_start_reaches_what_its_transitions_recorded(setup1):
    learner, task = setup1, "hand"
    space = learner.env.outcome_spaces[task]
    goals = space.sample(np.random.default_rng(4), 6)
    prefixes = learner.models.prefix_means(task, space.normalise(goals), learner.k, learner.max_primitives)
    assert any(prefixes)
    env = learner.env.clone()
    for g, found in zip(goals, prefixes):
        for m in found:
            assert 1 <= len(m.actions) < learner.memory.n_primitives[m.source]      # strict prefixes only
            assert m.procedure is None                                              # no procedure credited
            env.reset()
            obs = env.execute(m.actions)
            d = float(normalised_distance(space, g, obs.outcomes[task]))
            assert m.cost == pytest.approx(d * learner.gamma ** len(m.actions))


def test_exploit_gives_the_recorded_actions_where_no_model_plans_and_the_plan_elsewhere(chain):
    goals = np.full((3, 1), 0.5)
    recorded = chain.resolver.best_actions("noise", goals, chain.max_primitives)
    assert all(np.array_equal(a, r.actions) for a, r in zip(chain.exploit("noise", goals), recorded))
    planned = chain.exploit("b", np.full((3, 2), 0.3))
    assert all(a is None or (a.ndim == 2 and len(a) <= chain.max_primitives) for a in planned)


def test_the_merged_hierarchy_holds_the_model_edges_and_the_procedure_pairs(chain):
    h = chain.models.merged_hierarchy(chain, {"b": {"a,a": 0.3, "noise,a": 0.05}, "a": {"b,b": 0.2}})
    assert chain.models.edges() == {("b", "a")}
    assert h["b"]["a"] == {"models": 1.0, "procedures": 0.0, "test": 0.3}
    assert "noise" not in h["b"]                            # a test share under 0.1
    # two tasks: each has one candidate pair, whose P(best) = 1 says nothing and is left out
    assert h["a"]["b"] == {"models": 0.0, "procedures": 0.0, "test": 0.2}


def test_a_checkpoint_resumes_identically_past_its_procedures_and_kept_plans():
    overrides = {**FAST, "chime.max_context": 0}
    straight = make_learner("sgim-saht", Chain(), seed=0, overrides=overrides).run(200)
    cut = make_learner("sgim-saht", Chain(), seed=0, overrides=overrides).run(150)
    assert len(cut.tasks) == 2 and (cut.memory.procedure_spaces[:150, 0] >= 0).any()
    restored = ck.decode(*ck.encode(cut))
    restored.run(50)
    assert_same_learner(straight, restored)
    assert straight.models.store.n == restored.models.store.n
    assert straight.models.events == restored.models.events
    assert_same_structure(straight.hierarchy, restored.hierarchy)


def test_a_run_killed_at_a_random_moment_resumes_to_the_same_files(tmp_path):
    run = ["--env", "arm-pen-joysticks", "--algo", "sgim-saht", "--quiet", "--episodes", 500, "--seed", 1,
           "--eval-every", 250, "--checkpoint-every", 100,
           *[x for n in FEW for x in ("--set", f"{n}={FEW[n]}")]]
    reference, out = tmp_path / "reference", tmp_path / "killed"
    r = sgim("run", "--out", reference, *run)
    assert r.returncode == 0, r.stderr
    killed_after_first_checkpoint(["run", "--out", out, *run], out, 0.3)
    assert not (out / "summary.json").exists(), "the run finished before it was killed"
    r = sgim("run", "--out", out, *run, "--resume")
    assert r.returncode == 0, r.stderr
    assert "resumed from the checkpoint of episode" in r.stdout
    assert_same_run(reference, out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["discovered_models"] and "hierarchy_merged" in summary


def test_h_keeps_what_it_learned_when_the_task_set_grows_and_draws_only_current_tasks():
    from sgim.hierarchy import Hierarchy

    h = Hierarchy(2)
    for _ in range(20):
        h.update("t", ["a"], ("a", "a"), 0.9)
    assert h.tried("t", ["a", "b"]) == 20                    # "b" emerged: the posterior of (a, a) is kept
    shares = h.shares("t", ["a", "b"])
    assert set(shares) <= {"a,a", "a,b", "b,a", "b,b"} and max(shares, key=shares.get) == "a,a"
    rng = np.random.default_rng(0)
    assert all(h.draw("t", ["b"], rng) == ("b", "b") for _ in range(5))   # without "a": never (a, a)


def test_an_env_of_one_outcome_space_is_refused_in_one_line():
    from sgim.config import ConfigError

    with pytest.raises(ConfigError, match="simple-arm has one \\(hand\\): use chime there"):
        make_learner("sgim-saht", "simple-arm", seed=0)


@pytest.mark.parametrize("algo", ["sgim-saht", "chime"])
def test_evaluating_does_not_change_what_the_learner_learns_next(algo):
    """The test phase queries the models' local fits, which are cached when computed: a fit computed for a
    test goal would be used in training instead of one computed later.  A run evaluated halfway learns the
    same episodes as one that is not."""
    overrides = {**FAST, "chime.max_context": 0}
    straight = make_learner(algo, Chain(), seed=0, overrides=overrides).run(300)
    tested = make_learner(algo, Chain(), seed=0, overrides=overrides).run(150)
    goals = {k: s.sample(np.random.default_rng(1), 20) for k, s in tested.env.outcome_spaces.items()}
    before = {k: v.error for k, v in evaluate(tested, goals).items()}
    assert {k: v.error for k, v in evaluate(tested, goals).items()} == before     # and the test is repeatable
    for k, g in goals.items():
        tested.exploit(k, g[:5])   # a report's or a render's query (raw goals)
    tested.run(150)
    assert_same_learner(tested, straight)
