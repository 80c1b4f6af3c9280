# IQL (SPEC §5): one Q-network (hidden 64) shared by the UAVs, each learning from its own observation
# and reward with its own (double-Q) target; Huber loss as SB3's DQN. RL Zoo format: env-id keys.
# Budgets count agent-steps (3 per env step); buffer_size and batch_size count joint (team) transitions.
default: &default
  n_timesteps: !!float 6e6       # 2,000,000 env steps (Table 1)
  policy: AgentQPolicy
  n_envs: 8                      # env copies, 3 UAV slots each
  learning_rate: !!float 5e-4    # Table 1
  gamma: 0.99                    # Table 1
  buffer_size: 50000             # joint transitions (1,000 episodes; about 0.3 GB)
  learning_starts: 30000         # agent-steps of random actions first (200 episodes)
  batch_size: 256
  train_freq: 4                  # one update per 4 VecEnv steps (32 joint transitions), as QMIX: each transition
                                 # sampled ~8 times; at 1 (32 times) coverage 0.65 ± 0.19 over 3 seeds (docs/algorithms.md)
  gradient_steps: 1
  target_update_interval: 200    # gradient steps between hard target copies
  tau: 1.0
  exploration_fraction: 0.2
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  max_grad_norm: 10.0
  double_q: true
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    agent_id: true               # one-hot UAV index in the observation (shared network; docs/environment.md)
    gcla: false

METS-v1:
  <<: *default
