# SAC defaults per env ID (rl-baselines3-zoo style). Budgets are sized for a 2-core CPU:
# 100k env steps, 23-63 min a run there. docs/results.md reports what they reach.
default: &default
  n_timesteps: 100000
  n_envs: 1
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}
  normalize: {norm_obs: true, norm_reward: false}

# The hyperparameter search's best setting (docs/results.md "Hyperparameter search": rank 1 of
# 8 on hover-bend, its learning rate 6.74e-4 rounded). Searched on hover-bend only; the 3
# benchmark seeds on hover-bend and on circle-trace are trained with it.
searched: &searched
  <<: *default
  learning_rate: 6.7e-4
  gamma: 0.95
  tau: 0.005
  policy_kwargs: {net_arch: [128, 128]}

AeCoM/hover-bend-v0:
  <<: *searched
AeCoM/circle-trace-v0:
  <<: *searched
AeCoM/varying-tip-load-v0:
  <<: *default
AeCoM/aerial-grasp-v0:
  <<: *default
