# PPO defaults per env ID (rl-baselines3-zoo style). Budgets are sized for a 2-core CPU:
# minutes, not hours. The README reports what each budget reaches. 8 envs of 256 steps: a
# 2048-step rollout, on native vector env worlds that are cheaper per step the more share its
# Python (docs/performance.md); 4 envs of 512 steps score 8-16 return lower on the benchmark's
# seeds (docs/results.md).
default: &default
  n_timesteps: 300000
  n_envs: 8
  policy: MlpPolicy
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: {log_std_init: -1.0, net_arch: {pi: [128, 128], vf: [128, 128]}}
  normalize: {norm_obs: true, norm_reward: true}

AeCoM/hover-bend-v0:
  <<: *default

AeCoM/circle-trace-v0:
  <<: *default

AeCoM/varying-tip-load-v0:
  <<: *default

AeCoM/aerial-grasp-v0:
  <<: *default
  n_timesteps: 500000
