# QMIX (docs/environment.md, "Learners"): shared agent Q-network (hidden 64), monotonic mixer with hypernetworks on
# the global state, double Q, target networks, ε-greedy annealing, replay. RL Zoo format: env-id keys, with a default.
# Budgets count agent-steps (3 per env step); buffer_size and batch_size count joint (team) transitions. On METS-v1
# the Optuna study's best trial (studies/qmix_v1.log) tests as these values do over seeds 1-3 at 600,000 agent-steps
# (117.5 against 117.0 reward; docs/algorithms.md, "Tuning the baselines"): they stay.
default: &default
  n_timesteps: !!float 6e6       # 2,000,000 env steps (Table 1)
  policy: QMIXPolicy
  n_envs: 8                      # env copies, 3 UAV slots each
  learning_rate: !!float 5e-4    # Table 1
  gamma: 0.99                    # Table 1
  buffer_size: 50000             # joint transitions (1,000 episodes; about 0.85 GB)
  learning_starts: 30000         # agent-steps of random actions first (200 episodes)
  batch_size: 256
  train_freq: 4                  # one update per 4 VecEnv steps (32 joint transitions): each transition is
                                 # sampled ~8 times, as in SB3's DQN; at 1 (32 times) QMIX collapsed in 2 of 3
                                 # seeds (docs/algorithms.md)
  gradient_steps: 1
  target_update_interval: 200    # gradient steps between hard target copies
  tau: 1.0
  exploration_fraction: 0.2
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  max_grad_norm: 10.0
  double_q: true
  policy_kwargs: "dict(net_arch=[64, 64], mixer_embed_dim=32, hypernet_dim=64)"
  env_kwargs:
    agent_id: true               # one-hot UAV index (shared network): docs/environment.md, "Readings of the paper"
    gcla: false

METS-v1:
  <<: *default
