# STEE-MAPPO (masked): zoo_configs/stee_mappo.yml with the known-obstacle action masks (mask_known_obstacles: the
# actor never takes a move that ends within d_safe of a known obstacle; docs/algorithms.md) and a smaller entropy
# bonus (ent_coef 0.003, which lifted every seed at 600,000 agent-steps: docs/tuning.md, "The masked rows at
# 600,000 agent-steps"). Ours, beside the paper's rows: the env, its rules and its metrics are the same. The rest,
# as stee_mappo.yml:
# STEE-MAPPO: STEE critic, GCLA off (docs/environment.md, "Learners"). RL Zoo format: env-id keys, with a default.
# Table 1 gives: 2,000,000 env steps (x 3 UAVs = 6e6 agent-steps, docs/environment.md, "Protocol"), actor and critic
# learning rates 5e-4, hidden size 64, discount 0.99. The rest is the official MAPPO recipe, with fewer epochs and 4
# minibatches per rollout. On METS-v1 at 600,000 agent-steps the IPPO studies' best PPO values give STEE-MAPPO what
# these give (docs/tuning.md, "Tuning ETS-MAPPO").
default: &default
  n_timesteps: !!float 6e6
  policy: MAPPOPolicy
  n_envs: 8                # env copies, 3 UAV slots each
  n_steps: 200             # per slot and rollout: 4 episodes of 50 steps
  batch_size: 1200         # agent-steps per minibatch (4 per rollout)
  n_epochs: 5
  mask_known_obstacles: True
  critic_epochs: 2         # the critic steps in the first 2 passes only: the STEE critic is most of the
                           # cost; ETS-MAPPO on METS-v1 learns as well or better at twice the speed
                           # (docs/tuning.md, "Fewer critic passes")
  learning_rate: !!float 5e-4
  critic_learning_rate: !!float 5e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.003          # stee_mappo.yml: 0.01
  vf_coef: 1.0
  max_grad_norm: 10.0
  huber_delta: 10.0
  chunk_length: 10         # Y of Algorithm 1 (used by a recurrent critic)
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    agent_id: true         # one-hot UAV index in the observation: docs/environment.md, "Readings of the paper"
    gcla: false

METS-v1:
  <<: *default
