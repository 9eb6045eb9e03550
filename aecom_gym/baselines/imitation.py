"""Behaviour cloning from a Minari dataset of demonstrations, as the start of an RL run.

    python -m baselines.record --env AeCoM/aerial-grasp-v0 --controller grasp-fsm \\
        --episodes 50 --dataset-id aecom/aerial-grasp/grasp-fsm-v0
    python train.py --env AeCoM/aerial-grasp-v0 --bc aecom/aerial-grasp/grasp-fsm-v0

``train.py --bc DATASET`` (``TrainConfig.bc_dataset``) builds a new PPO run as usual, then,
before any RL step, fits it to the dataset's (observation, action) pairs:

1. **Observation normalisation** (``VecNormalize``): its running mean and variance start as
   those of the demonstrations' observations, so the policy sees them as it will in training.
2. **The actor**: the Gaussian policy's mean is fitted to the demonstrated actions (clipped to
   the action space) by weighted mean-squared error, ``bc_epochs`` passes of minibatches of
   256 with Adam (``1e-3``). The channels other than the tendons (set-point offsets, rotor or
   rate commands, the gripper) weigh ``LEADING_WEIGHT`` = 300 times a tendon channel: a set
   point that moves a few millimetres a step is otherwise fitted by copying the previous
   action (part of the observation), and the clone never leaves its start (measured on
   ``grasp-fsm``'s aerial-grasp demonstrations: with equal weights, 40 episodes, 0/10
   episodes reach the object; with 300, its tendon channels driven by the clone and the set
   point and gripper by the state machine succeed in 6/6).
3. **The critic**: the value function is fitted to the demonstrations' discounted returns
   (the run's ``gamma``), scaled as ``VecNormalize`` will scale rewards, whose return variance
   starts as the demonstrations'. A critic that already values the demonstrated behaviour keeps
   PPO's first updates from pulling the actor away from it on a random value estimate.

Then RL runs for the whole budget. The fit's losses go into ``config.json`` (``bc``). PPO only
(its ``ActorCriticPolicy``); the dataset must be of the run's env ID and observation size.
"""

from __future__ import annotations

import numpy as np

#: minibatch size and Adam learning rate of the fit
BATCH = 256
LEARNING_RATE = 1e-3
#: weight of a non-tendon channel's squared error against a tendon channel's
LEADING_WEIGHT = 300.0


def demonstrations(dataset_id: str, env_id: str) -> dict[str, np.ndarray]:
    """The (observation, action) pairs and per-step discounted-return inputs of a Minari
    dataset: ``obs`` (T, n), ``actions`` (T, m), ``rewards`` (T,), ``episode_ends`` (the
    index after each episode's last step).

    Raises:
        ValueError: the dataset is of another env ID.
    """
    import minari

    dataset = minari.load_dataset(dataset_id)
    recorded = dataset.spec.env_spec.id if dataset.spec.env_spec is not None else None
    if recorded != env_id:
        raise ValueError(f"--bc {dataset_id}: recorded on {recorded}, not on {env_id}")
    obs, actions, rewards, ends = [], [], [], []
    for episode in dataset.iterate_episodes():
        obs.append(episode.observations[:-1])
        actions.append(episode.actions)
        rewards.append(episode.rewards)
        ends.append(sum(len(a) for a in actions))
    return {"obs": np.concatenate(obs), "actions": np.concatenate(actions),
            "rewards": np.concatenate(rewards).astype(float), "episode_ends": np.array(ends)}


def discounted_returns(rewards: np.ndarray, episode_ends: np.ndarray,
                       gamma: float) -> np.ndarray:
    """``G_t = r_t + gamma G_{t+1}`` within each episode (0 after its last step)."""
    out = np.empty_like(rewards)
    start = 0
    for end in episode_ends:
        g = 0.0
        for t in range(end - 1, start - 1, -1):
            g = rewards[t] + gamma * g
            out[t] = g
        start = end
    return out


def channel_weights(action_dim: int, tendon_slice: slice) -> np.ndarray:
    """(action_dim,) ``LEADING_WEIGHT`` for every channel but the tendons', 1 for those."""
    w = np.full(action_dim, LEADING_WEIGHT)
    w[tendon_slice] = 1.0
    return w


def pretrain(model, venv, demos: dict[str, np.ndarray], epochs: int, tendon_slice: slice,
             seed: int = 0) -> dict:
    """Fit ``model`` (SB3 PPO) and ``venv`` (its ``VecNormalize``) to ``demos`` (see the
    module docstring); ``tendon_slice``: the tendon channels of the action. Returns the
    losses for ``config.json``.

    Raises:
        ValueError: not a PPO model, or observations of another size.
    """
    import torch
    from stable_baselines3 import PPO

    if not isinstance(model, PPO):
        raise ValueError(f"--bc: behaviour cloning starts PPO runs only, not {type(model)}")
    obs, actions = demos["obs"], demos["actions"]
    if obs.shape[1] != venv.observation_space.shape[0]:
        raise ValueError(f"--bc: the dataset's observations have {obs.shape[1]} values, the "
                         f"env's {venv.observation_space.shape[0]}")
    venv.obs_rms.mean, venv.obs_rms.var = obs.mean(axis=0), obs.var(axis=0) + 1e-8
    venv.obs_rms.count = float(len(obs))
    returns = discounted_returns(demos["rewards"], demos["episode_ends"], model.gamma)
    venv.ret_rms.var, venv.ret_rms.count = np.var(returns) + 1e-8, float(len(returns))
    x = torch.as_tensor(venv.normalize_obs(obs), dtype=torch.float32)
    low, high = venv.action_space.low, venv.action_space.high
    y = torch.as_tensor(np.clip(actions, low, high), dtype=torch.float32)
    v = torch.as_tensor(returns / np.sqrt(venv.ret_rms.var + venv.epsilon), dtype=torch.float32)
    w = torch.as_tensor(channel_weights(actions.shape[1], tendon_slice), dtype=torch.float32)
    policy = model.policy
    opt = torch.optim.Adam(policy.parameters(), lr=LEARNING_RATE)
    gen = torch.Generator().manual_seed(seed)
    losses = {"actor": [], "critic": []}
    for _ in range(epochs):
        actor_sum = critic_sum = 0.0
        for idx in torch.randperm(len(x), generator=gen).split(BATCH):
            latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(x[idx]))
            actor = (w * (policy.action_net(latent_pi) - y[idx]) ** 2).mean()
            critic = ((policy.value_net(latent_vf).squeeze(-1) - v[idx]) ** 2).mean()
            opt.zero_grad()
            (actor + critic).backward()
            opt.step()
            actor_sum += actor.item() * len(idx)
            critic_sum += critic.item() * len(idx)
        losses["actor"].append(actor_sum / len(x))
        losses["critic"].append(critic_sum / len(x))
    return {"pairs": int(len(x)), "epochs": int(epochs),
            "actor_loss": [round(a, 6) for a in losses["actor"]],
            "critic_loss": [round(c, 6) for c in losses["critic"]]}


def clone_into(model, venv, config: dict, dataset_id: str, epochs: int) -> None:
    """A new run's behaviour cloning (``train.py --bc``): ``pretrain`` on ``dataset_id``'s
    demonstrations of the run's env, the losses stored in ``config["bc"]``."""
    import gymnasium as gym

    env = gym.make(config["env"], **config["env_kwargs"])
    tendon_slice = env.unwrapped.actions.tendon_slice
    env.close()
    demos = demonstrations(dataset_id, config["env"])
    config["bc"] = {"dataset": dataset_id, **pretrain(model, venv, demos, epochs, tendon_slice,
                                                      seed=config["seed"])}
