"""Expert demonstrations round-trip through Minari and replay exactly."""
import numpy as np
import pytest


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, monkeypatch_module=None):
    import os
    root = tmp_path_factory.mktemp("minari")
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    from baselines.expert.demos import collect
    ds, succ = collect("EvaHandrail-v0", 2, "eva/test-handrail-expert-v0", seed=3)
    yield ds, succ
    if old is None:
        os.environ.pop("MINARI_DATASETS_PATH", None)
    else:
        os.environ["MINARI_DATASETS_PATH"] = old


def test_roundtrip(dataset):
    from baselines.expert.demos import load_demos
    ds, succ = dataset
    back = load_demos("eva/test-handrail-expert-v0")
    assert back.total_episodes == 2
    ep = next(back.iterate_episodes())
    n = len(ep.actions)
    assert ep.observations.shape == (n + 1, 67) and ep.actions.shape == (n, 8)
    assert ep.rewards.shape == (n,) and ep.terminations.shape == (n,) and ep.truncations.shape == (n,)
    assert ep.terminations[-1] or ep.truncations[-1]
    assert ep.infos["wrench_W"].shape == (n + 1, 2, 6)
    # the expert reached the goal in the stored episode: final position error from the observation
    assert np.linalg.norm(ep.observations[-1, 0:3]) <= 0.03 + 1e-9 or not succ[0]
    assert sum(succ) >= 1


def test_replay_reproduces_observations(dataset):
    from baselines.expert.demos import load_demos
    back = load_demos("eva/test-handrail-expert-v0")
    env = back.recover_environment()
    assert type(env).__name__ == "StartKick"  # the spec recreates the wrapper too
    for ep in back.iterate_episodes():
        obs, _ = env.reset(seed=int(ep.id) + 3)
        assert np.allclose(obs, ep.observations[0], atol=1e-12)
        for k, a in enumerate(ep.actions):
            obs, r, term, trunc, _ = env.step(a)
            assert np.allclose(obs, ep.observations[k + 1], atol=1e-9), f"step {k}"
            assert r == pytest.approx(ep.rewards[k])
        assert term == ep.terminations[-1] and trunc == ep.truncations[-1]
        break
    env.close()


def test_bad_arguments():
    from baselines.expert.demos import collect, make_env
    with pytest.raises(ValueError, match="env"):
        make_env("CartPole-v1")
    with pytest.raises(ValueError, match="episodes"):
        collect("EvaHandrail-v0", 0, "eva/x-v0")
    with pytest.raises(ValueError, match="action_noise"):
        make_env("EvaHandrail-v0", action_noise=-0.1)


class _Spy:
    """Records the actions the env below a wrapper receives."""

    def __init__(self, env):
        self.env, self.seen = env, []
        self._step = env.step
        env.step = self._record

    def _record(self, a):
        self.seen.append(np.array(a, dtype=np.float64))
        return self._step(a)


def test_action_noise_perturbs_only_the_continuous_entries_and_is_seeded():
    import gymnasium as gym

    from baselines.expert.perturb import ActionNoise

    def run(seed, sigma=0.05):
        inner = gym.make("EvaHandrail-v0")
        spy = _Spy(inner)
        env = ActionNoise(inner, sigma=sigma)
        env.reset(seed=seed)
        a = np.zeros(8, np.float32)
        a[[3, 7]] = 1.0
        a[0] = 0.999
        given = [a.copy() for _ in range(50)]
        obs = [env.step(x)[0] for x in given]
        return np.array(spy.seen), np.array(given), np.array(obs)

    ex, given, obs = run(5)
    d = ex - given
    assert np.all(d[:, [3, 7]] == 0.0)  # grasp commands untouched
    cont = d[:, [1, 2, 4, 5, 6]]
    assert 0.04 < cont.std() < 0.06 and abs(cont.mean()) < 0.01  # N(0, 0.05^2)
    assert np.all(ex <= 1.0) and ex[:, 0].max() == 1.0  # clipped to the action space
    ex2, _, obs2 = run(5)
    assert np.array_equal(ex, ex2) and np.array_equal(obs, obs2)  # the reset seed fixes the noise
    ex3, _, _ = run(6)
    assert not np.array_equal(ex, ex3)
    ex0, given0, _ = run(5, sigma=0.0)
    assert np.array_equal(ex0, given0)
    with pytest.raises(ValueError, match="sigma"):
        ActionNoise(gym.make("EvaHandrail-v0"), sigma=float("inf"))


def test_dart_dataset_records_clean_actions_and_replays(tmp_path, monkeypatch):
    """With action noise the dataset holds the expert's clean actions, and its recovered env
    (StartKick + ActionNoise, from the spec) replays them to the same observations."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    from baselines.expert.demos import collect, load_demos

    ds, _ = collect("EvaHandrail-v0", 1, "eva/test-dart-v0", seed=4, action_noise=0.05)
    back = load_demos("eva/test-dart-v0")
    assert "ActionNoise" in back.storage.metadata["description"]
    env = back.recover_environment()
    assert type(env).__name__ == "ActionNoise" and type(env.env).__name__ == "StartKick"
    ep = next(back.iterate_episodes())
    obs, _ = env.reset(seed=4)
    assert np.allclose(obs, ep.observations[0], atol=1e-12)
    for k, a in enumerate(ep.actions[:100]):
        obs = env.step(a)[0]
        assert np.allclose(obs, ep.observations[k + 1], atol=1e-9), f"step {k}"
    # the executed actions were not the recorded ones: without the noise the replay departs
    plain = back.recover_environment().env  # StartKick only
    obs, _ = plain.reset(seed=4)
    for a in ep.actions[:100]:
        obs = plain.step(a)[0]
    assert not np.allclose(obs, ep.observations[100], atol=1e-6)
    env.close()
