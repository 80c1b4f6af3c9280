# MADDPG on discrete moves (docs/environment.md, "Learners"): shared Gumbel-softmax actor (hidden 64), a centralized
# critic on the global state and the joint one-hot action, Polyak-averaged targets. RL Zoo format: env-id keys.
# Budgets count agent-steps (3 per env step); buffer_size and batch_size count joint (team) transitions.
default: &default
  n_timesteps: !!float 6e6       # 2,000,000 env steps (Table 1)
  policy: MADDPGPolicy
  n_envs: 8                      # env copies, 3 UAV slots each
  learning_rate: !!float 1.15e-3 # the MADDPG study's best trial 6 (Table 1: 5e-4); docs/algorithms.md
  gamma: 0.99                    # Table 1
  buffer_size: 50000             # joint transitions (1,000 episodes; about 0.85 GB)
  learning_starts: 30000         # agent-steps of random actions first (200 episodes)
  batch_size: 128                # trial 6 (256 learns the same at 600,000 agent-steps, at 1.4x the cost)
  train_freq: 1                  # one update per VecEnv step: at 2 (trial 6) or 4 it learns less (docs/algorithms.md)
  gradient_steps: 1
  tau: 0.0023                    # Polyak coefficient of the targets (trial 6)
  policy_delay: 1
  gumbel_temperature: 1.89       # trial 6
  logit_reg: 0.001
  exploration_fraction: 0.2      # ε-greedy on top of the actor's samples
  exploration_initial_eps: 0.3
  exploration_final_eps: 0.02
  max_grad_norm: 10.0
  policy_kwargs: "dict(net_arch=[64, 64], critic_net_arch=[64, 64], critic_lr_scale=3.87)"  # the critic's lr 3.87x the actor's (trial 6)
  env_kwargs:
    agent_id: true
    gcla: false

METS-v1:
  <<: *default
