# IPPO (masked): independent PPO with action masks, sb3-contrib's MaskablePPO ("MlpPolicy"), on each UAV's flat
# observation, one policy shared by the UAVs (every VecEnv slot is a UAV), each slot's value from its own
# observation. It never takes a move that the VecEnv's action masks forbid (env_method("action_masks"): moves
# ending within d_safe of a known obstacle). RL Zoo format: env-id keys, with a default. Table 1 gives:
# 2,000,000 env steps (x 3 UAVs = 6e6 agent-steps, SPEC §6), learning rate 5e-4, hidden size 64, discount 0.99.
# The rest is zoo_configs/mappo.yml's values (the official MAPPO recipe's, untuned here), in PPO's keywords.
default: &default
  n_timesteps: !!float 6e6
  policy: MlpPolicy
  n_envs: 8                # env copies, 3 UAV slots each (mappo.yml)
  n_steps: 200             # per slot and rollout: 4 episodes of 50 steps (mappo.yml)
  batch_size: 1200         # agent-steps per minibatch, 4 per rollout (mappo.yml)
  n_epochs: 5              # mappo.yml
  learning_rate: !!float 5e-4  # Table 1
  gamma: 0.99              # Table 1
  gae_lambda: 0.95         # mappo.yml
  clip_range: 0.2          # mappo.yml
  ent_coef: 0.01           # mappo.yml
  vf_coef: 1.0             # mappo.yml
  max_grad_norm: 10.0      # mappo.yml
  policy_kwargs: "dict(net_arch=[64, 64])"  # Table 1: hidden 64 (actor and critic, SB3's separate MLPs)
  env_kwargs:
    agent_id: true         # one-hot UAV index in the observation (shared policy; docs/environment.md)
    gcla: false

METS-v1:
  <<: *default
