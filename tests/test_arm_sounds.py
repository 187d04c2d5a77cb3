"""Setup2: sound model, strike rule, tune order, scripted solver, WAV output, parameters."""


import numpy as np
import pytest

from sgim.envs import make_env
from sgim.envs.sound import db_to_amplitude, midi_to_hz, note_name, synthesise
from sgim.report.episodes import read_wav, render, write_sound, write_wav


@pytest.fixture
def env():
    return make_env("arm-sounds")


def _to(env, via, end):
    return env.primitive_to(np.asarray(via, float), np.asarray(end, float))


def _tap(env, p):
    """Strike at p: pull back towards the base by 0.15, return to p."""
    p = np.asarray(p, float)
    return _to(env, 0.8 * p, p) if np.linalg.norm(p) > 0.5 else _to(env, p - [0, 0.15], p)


PB, PG = np.array([0.0, 0.6]), np.array([0.25, 0.7])     # blue sounds (54, -12), green (81, -6)




@pytest.mark.parametrize("obj, where, sound", [
    ("blue", [0.0, 0.6], [54.0, -12.0]),          # board centre: middle of C3..C4, middle of -24..0 dB
    ("green", [0.25, 0.7], [81.0, -6.0]),         # u = 0.75 of C5..C6, v = 0.75
    ("blue", [-0.5, 0.4], [48.0, -24.0]),         # near-left corner: lowest and softest
    ("green", [0.5, 0.8], [84.0, 0.0]),           # far-right corner: highest and loudest
])
def test_sound_model_by_hand(env, obj, where, sound):
    np.testing.assert_allclose(env.sound_at(obj, where), sound, atol=1e-12)
    np.testing.assert_allclose(env.placement_of(obj, sound), where, atol=1e-12)


def test_no_sound_off_the_board_and_unit_conversions(env):
    assert np.isnan(env.sound_at("blue", [0.0, 0.3])).all()
    np.testing.assert_allclose(midi_to_hz([69, 57, 81]), [440.0, 220.0, 880.0])
    np.testing.assert_allclose(db_to_amplitude([0, -20]), [1.0, 0.1])
    assert note_name(60) == "C4" and note_name(49) == "C#3"
    with pytest.raises(ValueError, match="outside the blue"):
        env.placement_of("blue", [70.0, -6.0])


def test_a_sound_needs_the_object_placed_then_struck(env):
    env.reset()
    obs = env.execute(_to(env, env.starts[0], PB)[None])                 # placed on the board: silent
    np.testing.assert_allclose(obs.outcomes["blue"], PB, atol=1e-9)
    assert obs.changed["blue"] and not obs.changed["blue_sound"] and np.isnan(obs.outcomes["blue_sound"]).all()
    obs = env.execute(_tap(env, PB)[None])                                # struck by the next primitive
    assert obs.changed["blue_sound"]
    np.testing.assert_allclose(obs.outcomes["blue_sound"], [54.0, -12.0], atol=1e-9)
    np.testing.assert_allclose(obs.outcomes["blue"], PB, atol=1e-9)       # carried back to where it was struck
    assert not obs.changed["green_sound"] and not obs.changed["tune"]


def test_no_sound_when_struck_off_the_board_or_carried_across_it(env):
    off = np.array([0.0, 0.3])
    env.reset()
    obs = env.execute(np.array([_to(env, env.starts[0], off), _tap(env, off)]))
    assert obs.changed["blue"] and not obs.changed["blue_sound"]
    env.reset()
    obs = env.execute(_to(env, env.starts[0], [0.4, 0.6])[None])         # crossing the board, then released on it
    assert not obs.changed["blue_sound"] and env.sounds == []


def test_one_primitive_never_sounds(env):
    rng = np.random.default_rng(7)
    for a in env.action_space.sample(rng, 300):
        env.reset()
        obs = env.execute(a[None])
        assert not (obs.changed["blue_sound"] or obs.changed["green_sound"] or obs.changed["tune"])


def test_released_object_is_not_taken_by_the_next_primitive(env):
    env.reset()
    env.execute(_to(env, env.starts[0], PB)[None])
    obs = env.execute(_to(env, [0.0, -0.5], [0.3, -0.6])[None])          # starts on it, leaves, never comes back
    np.testing.assert_allclose(obs.outcomes["blue"], PB, atol=1e-9)
    assert not obs.changed["blue_sound"]


def _play(env, j, p):
    return np.array([_to(env, env.starts[j], p), _tap(env, p)])


def test_tune_needs_both_sounds_in_order(env):
    env.reset()
    obs = env.execute(_play(env, 0, PB))
    assert obs.changed["blue_sound"] and not obs.changed["tune"]          # one sound is no tune
    env.reset()
    obs = env.execute(np.vstack([_play(env, 1, PG), _play(env, 0, PB)]))  # green first, then blue
    assert obs.changed["blue_sound"] and obs.changed["green_sound"]
    assert not obs.changed["tune"] and np.isnan(obs.outcomes["tune"]).all()


def test_scripted_four_primitives_play_the_expected_tune(env):
    actions = np.array([_to(env, env.starts[0], PB), _tap(env, PB), _to(env, env.starts[1], PG), _tap(env, PG)])
    env.reset()
    obs = env.execute(actions)
    assert obs.changed["tune"]
    np.testing.assert_allclose(obs.outcomes["tune"], [54.0, -12.0, 81.0, -6.0], atol=1e-9)
    np.testing.assert_allclose(obs.outcomes["green_sound"], [81.0, -6.0], atol=1e-9)
    (b, _, _, tb), (g, _, _, tg) = env.sounds
    assert (b, g) == (0, 1) and 1 < tb < 2 < 3 < tg < 4                  # struck during primitives 2 and 4
    # interleaved (place blue, place green, strike blue, strike green): the same tune
    env.reset()
    obs = env.execute(actions[[0, 2, 1, 3]])
    np.testing.assert_allclose(obs.outcomes["tune"], [54.0, -12.0, 81.0, -6.0], atol=1e-9)


def test_demonstrate_reaches_every_space(env):
    rng = np.random.default_rng(11)
    for space in env.outcome_spaces:
        for _ in range(15):
            actions = env.demonstrate(space, rng)
            env.reset()
            assert env.execute(actions).changed[space], space
    assert len(env.demonstrate("tune", rng)) == 4 and len(env.demonstrate("green_sound", rng)) == 2
    with pytest.raises(ValueError, match="unknown outcome space"):
        env.demonstrate("drawing", rng)


def test_wav_of_a_tune(env, tmp_path):
    actions = np.vstack([_play(env, 0, PB), _play(env, 1, PG)])
    path = write_sound(env, actions, tmp_path / "tune.wav")
    x, rate = read_wav(path)
    n = int(round(env.note_duration * rate))
    assert rate == 22050 and len(x) == 2 * n                               # two notes of 0.5 s
    for note, pitch, level in ((x[:n], 54.0, -12.0), (x[n:], 81.0, -6.0)):
        spectrum = np.abs(np.fft.rfft(note))
        peak = np.fft.rfftfreq(len(note), 1 / rate)[np.argmax(spectrum)]
        assert abs(peak - midi_to_hz(pitch)) <= rate / len(note)           # within one FFT bin (2 Hz)
        assert np.max(np.abs(note)) <= db_to_amplitude(level) + 1e-4
    rms = [np.sqrt(np.mean(x[:n] ** 2)), np.sqrt(np.mean(x[n:] ** 2))]
    assert rms[0] > 0.01                                                   # not silent
    assert rms[1] / rms[0] == pytest.approx(db_to_amplitude(-6.0 + 12.0), rel=0.05)   # 6 dB louder
    assert path.read_bytes() == write_sound(env, actions, tmp_path / "again.wav").read_bytes()


def test_wav_needs_a_sound(env, tmp_path):
    with pytest.raises(ValueError, match="made no sound"):
        write_sound(env, _to(env, env.starts[0], PB)[None], tmp_path / "x.wav")
    with pytest.raises(NotImplementedError, match="makes no sound"):
        write_sound(make_env("arm-pen-joysticks"), np.zeros((1, 6)), tmp_path / "y.wav")
    assert not list(tmp_path.iterdir())


def test_synthesise_and_write_wav_check_their_input(tmp_path):
    x = synthesise([[440.0, 0.5]], sample_rate=8000, note_duration=0.25)
    assert x.shape == (2000,) and np.max(np.abs(x)) <= 0.5
    for bad, key in (([[440.0, 2.0]], "amplitudes"), ([[5000.0, 0.5]], "frequencies"), ([], "notes")):
        with pytest.raises(ValueError, match=key):
            synthesise(bad, sample_rate=8000)
    with pytest.raises(ValueError, match="note_duration"):
        synthesise([[440.0, 0.5]], note_duration=0.0)
    with pytest.raises(ValueError, match="sample_rate"):
        write_wav(tmp_path / "a.wav", x, sample_rate=44.1)
    y, rate = read_wav(write_wav(tmp_path / "a.wav", x, 8000))
    assert rate == 8000 and np.max(np.abs(y - x)) <= 1 / 32767












def test_cli_render_with_wav(tmp_path):
    from typer.testing import CliRunner

    from sgim.cli import app

    runner = CliRunner()
    r = runner.invoke(app, ["render", "--env", "arm-sounds", "--demo", "tune", "--seed", "3",
                            "--out", str(tmp_path / "t.png"), "--wav", str(tmp_path / "t.wav")])
    assert r.exit_code == 0, r.output
    assert read_wav(tmp_path / "t.wav")[0].size == 2 * 11025
    for env_name, demo, message in (("arm-sounds", "blue", "made no sound"),
                                    ("arm-pen-joysticks", "pen", "makes no sound")):
        r = runner.invoke(app, ["render", "--env", env_name, "--demo", demo, "--out", str(tmp_path / "x.png"),
                                "--wav", str(tmp_path / "x.wav")])
        assert r.exit_code == 2 and message in r.output
        assert not (tmp_path / "x.wav").exists() and not (tmp_path / "x.png").exists()


def test_learners_run_unchanged():
    import sgim

    for algo in ("random", "sagg-riac"):
        learner = sgim.make_learner(algo, "arm-sounds", seed=0).run(60)
        scores = sgim.evaluate(learner, sgim.load_test_goals("arm-sounds"))
        assert set(scores) == {"hand", "blue", "green", "blue_sound", "green_sound", "tune"}
