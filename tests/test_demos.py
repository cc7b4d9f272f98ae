"""Expert demonstrations round-trip through Minari and replay exactly."""
import numpy as np
import pytest


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, monkeypatch_module=None):
    import os
    root = tmp_path_factory.mktemp("minari")
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    from baselines.demos import collect
    ds, succ = collect("EvaHandrail-v0", 2, "eva/test-handrail-expert-v0", seed=3)
    yield ds, succ
    if old is None:
        os.environ.pop("MINARI_DATASETS_PATH", None)
    else:
        os.environ["MINARI_DATASETS_PATH"] = old


def test_roundtrip(dataset):
    from baselines.demos import load_demos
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
    from baselines.demos import load_demos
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
    from baselines.demos import collect, make_env
    with pytest.raises(ValueError, match="env"):
        make_env("CartPole-v1")
    with pytest.raises(ValueError, match="episodes"):
        collect("EvaHandrail-v0", 0, "eva/x-v0")
