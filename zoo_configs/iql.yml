# IQL (docs/environment.md, "Learners"): one Q-network (hidden 64) shared by the UAVs, each learning from its own
# observation and reward with its own (double-Q) target; Huber loss as SB3's DQN. RL Zoo format: env-id keys. Budgets
# count agent-steps (3 per env step); buffer_size and batch_size count joint (team) transitions. Tuned on METS-v1: the
# best of 13 trials at 300,000 agent-steps (studies/iql_v1.log, trial 8) gives the learning rate, batch size, target
# interval, exploration and train_freq; over seeds 1-3 at 600,000 agent-steps it tests at 120.6 +/- 5.9 reward, 0.90
# coverage, 6.9 collisions, against 106.0 +/- 18.4, 0.83, 11.7 with Table 1's learning rate and the earlier values
# (docs/algorithms.md, "Tuning the baselines").
default: &default
  n_timesteps: !!float 6e6       # 2,000,000 env steps (Table 1)
  policy: AgentQPolicy
  n_envs: 8                      # env copies, 3 UAV slots each
  learning_rate: !!float 1.763e-3  # tuned (Table 1: 5e-4)
  gamma: 0.99                    # Table 1
  buffer_size: 50000             # joint transitions (1,000 episodes; about 0.3 GB)
  learning_starts: 30000         # agent-steps of random actions first (200 episodes)
  batch_size: 512
  train_freq: 8                  # one update per 8 VecEnv steps (64 joint transitions): each transition sampled
                                 # ~8 times (batches of 512)
  gradient_steps: 1
  target_update_interval: 1000   # gradient steps between hard target copies
  tau: 1.0
  exploration_fraction: 0.2176
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.0833
  max_grad_norm: 10.0
  double_q: true
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    agent_id: true               # one-hot UAV index (shared network): docs/environment.md, "Readings of the paper"
    gcla: false

METS-v1:
  <<: *default
