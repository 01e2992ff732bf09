"""PPO's update as the official implementations run it: advantages normalised once per rollout."""

import torch

import cuco_bench.rl.gae as gae
from cuco_bench.envs import VoxelVectorEnv
from cuco_bench.rl.policy import MLPActorCritic
from cuco_bench.rl.ppo import PPO, PPOConfig


def test_advantages_are_normalised_once_over_the_whole_rollout(monkeypatch):
    env = VoxelVectorEnv("walker", [[[3, 3], [3, 3]]] * 2)
    policy = MLPActorCritic(env.single_observation_space.shape[0], env.single_action_space.shape[0])
    ppo = PPO(env, policy, PPOConfig(num_envs=2, num_steps=16, epochs=2, minibatches=4), seed=0)
    calls = []
    real = gae.normalise_advantages

    def spy(adv):
        calls.append(adv.shape)
        return real(adv)

    monkeypatch.setattr(gae, "normalise_advantages", spy)
    ppo.iteration()
    assert calls == [(32,)]  # one call, over all 2 x 16 samples, not one per minibatch
    x = torch.tensor([1.0, 2.0, 4.0])
    assert torch.allclose(real(x), (x - x.mean()) / (x.std() + 1e-5))
