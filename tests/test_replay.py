import numpy as np

from dgail.envs import RewardFn
from dgail.replay import EpisodeReplay, her_future_probability, sample_transitions

T = 50


def fake_episodes(n):
    """Episodes whose achieved goal encodes (episode, t) so relabelled goals can be traced."""
    ep = np.arange(n)[:, None, None].astype(np.float32)
    t = np.arange(T + 1)[None, :, None].astype(np.float32)
    ag = np.concatenate([np.broadcast_to(ep, (n, T + 1, 1)), np.broadcast_to(t, (n, T + 1, 1)),
                         np.full((n, T + 1, 1), 0.42, np.float32)], axis=-1)
    return {
        "observation": np.random.default_rng(0).normal(size=(n, T + 1, 25)).astype(np.float32),
        "achieved_goal": ag.copy(),
        "desired_goal": np.full((n, T + 1, 3), -7.0, np.float32),
        "action": np.zeros((n, T, 4), np.float32),
    }


def test_her_goals_come_from_the_same_episodes_future():
    episodes = fake_episodes(6)
    rng = np.random.default_rng(0)
    batch = sample_transitions(episodes, 6, 5000, rng, future_p=her_future_probability(4))
    rel = batch["relabelled"]
    assert 0.75 < rel.mean() < 0.85  # k=4 -> 0.8
    goal_ep, goal_t = batch["goal"][rel, 0], batch["goal"][rel, 1]
    np.testing.assert_array_equal(goal_ep, batch["episode_index"][rel])
    assert np.all(goal_t >= batch["t"][rel] + 1) and np.all(goal_t <= T)
    # every future offset is reachable, including the final achieved goal
    assert goal_t.max() == T
    np.testing.assert_array_equal(batch["goal"][~rel], -7.0)


def test_rewards_are_recomputed_with_the_envs_compute_reward():
    compute_reward = RewardFn("push")
    episodes = fake_episodes(4)
    # make some relabelled goals land within the 5 cm threshold of the next achieved goal
    episodes["achieved_goal"][:, :, :2] *= 0.001
    batch = sample_transitions(episodes, 4, 2000, np.random.default_rng(1), 0.8, compute_reward)
    dist = np.linalg.norm(batch["ag_next"] - batch["goal"], axis=-1)
    np.testing.assert_array_equal(batch["reward"], -(dist > 0.05).astype(np.float32))
    assert (batch["reward"] == 0).any() and (batch["reward"] == -1).any()
    np.testing.assert_array_equal(batch["reward"][~batch["relabelled"]], -1.0)


def test_ring_buffer_keeps_latest_episodes_in_order():
    replay = EpisodeReplay(3, T, {"observation": 25, "achieved_goal": 3, "desired_goal": 3,
                                  "action": 4})
    eps = fake_episodes(5)
    replay.store({k: v[:2] for k, v in eps.items()})
    replay.store({k: v[2:] for k, v in eps.items()})
    assert len(replay) == 3 and replay.total_stored == 5
    recent = replay.recent(3)
    np.testing.assert_array_equal(recent["achieved_goal"][:, 0, 0], [2, 3, 4])


def test_a_cycle_gathered_at_once_equals_its_batches_sampled_one_by_one():
    """Trainers draw every batch of a cycle in order and gather (and preprocess) them in one call:
    the rows and the random stream must be exactly those of sampling batch by batch."""
    compute_reward = RewardFn("push")
    replay = EpisodeReplay(8, T, {"observation": 25, "achieved_goal": 3, "desired_goal": 3,
                                  "action": 4})
    replay.store(fake_episodes(6))
    one_rng, cycle_rng = np.random.default_rng(5), np.random.default_rng(5)
    one_by_one = [replay.sample(32, one_rng, 0.8, compute_reward) for _ in range(4)]
    at_once = replay.gather([replay.draw(32, cycle_rng, 0.8) for _ in range(4)], compute_reward)
    for i, batch in enumerate(one_by_one):
        for key, value in batch.items():
            np.testing.assert_array_equal(value, at_once[key][32 * i:32 * (i + 1)], err_msg=key)
    assert one_rng.random() == cycle_rng.random()  # the streams continue alike
