# IPPO (masked): independent PPO with action masks, sb3-contrib's MaskablePPO ("MlpPolicy"), on each UAV's flat
# observation, one policy shared by the UAVs (every VecEnv slot is a UAV), each slot's value from its own observation.
# It never takes a move that the VecEnv's action masks forbid (env_method("action_masks"): moves ending within d_safe
# of a known obstacle). RL Zoo format: env-id keys, with a default. Table 1 gives:
# 2,000,000 env steps (x 3 UAVs = 6e6 agent-steps, docs/environment.md, "Protocol"), hidden size 64, discount 0.99.
# Tuned on METS-v1 (docs/algorithms.md, "Tuning"): the learning rate, epochs, entropy coefficient and GAE lambda are
# the best trial of studies/ippo_masked_v1.log (-optimize, 300,000 agent-steps per trial, seed 7), confirmed over
# seeds 1-3 at 600,000 agent-steps (docs/tuning.md); the rest is zoo_configs/mappo.yml's values (the official MAPPO
# recipe's), in PPO's keywords.
default: &default
  n_timesteps: !!float 6e6
  policy: MlpPolicy
  n_envs: 8                # env copies, 3 UAV slots each (mappo.yml)
  n_steps: 200             # per slot and rollout: 4 episodes of 50 steps (mappo.yml)
  batch_size: 1200         # agent-steps per minibatch, 4 per rollout (mappo.yml)
  n_epochs: 14             # tuned (mappo.yml: 5)
  learning_rate: !!float 7.2e-4  # tuned (Table 1: 5e-4)
  gamma: 0.99              # Table 1
  gae_lambda: 0.9          # tuned (mappo.yml: 0.95)
  clip_range: 0.2          # mappo.yml
  ent_coef: !!float 1.4e-3 # tuned (mappo.yml: 0.01)
  vf_coef: 1.0             # mappo.yml
  max_grad_norm: 10.0      # mappo.yml
  policy_kwargs: "dict(net_arch=[64, 64])"  # Table 1: hidden 64 (actor and critic, SB3's separate MLPs)
  env_kwargs:
    agent_id: true         # one-hot UAV index (shared policy): docs/environment.md, "Readings of the paper"
    gcla: false

METS-v1:
  <<: *default
