# ETS-MAPPO with a convolutional actor (ours, beside the paper's rows): the ets_mappo config, and an actor that
# reads, beside its flat observation, 8-channel 3 x 3 convolutional features of its LSFV window
# (sb3_mets.common.lsfv_conv; docs/algorithms.md). The observation is the paper's; only the actor's network differs.
default: &default
  n_timesteps: !!float 6e6
  policy: MAPPOPolicy
  n_envs: 8                # env copies, 3 UAV slots each
  n_steps: 200             # per slot and rollout: 4 episodes of 50 steps
  batch_size: 1200         # agent-steps per minibatch (4 per rollout)
  n_epochs: 5
  critic_epochs: 2         # the critic steps in the first 2 passes only: the STEE critic is most of the
                           # cost; ETS-MAPPO on METS-v1 learns as well or better at twice the speed
                           # (docs/tuning.md, "Fewer critic passes")
  learning_rate: !!float 5e-4
  critic_learning_rate: !!float 5e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 10.0
  huber_delta: 10.0
  chunk_length: 10         # Y of Algorithm 1 (used by a recurrent critic)
  policy_kwargs: "dict(net_arch=[64, 64], lsfv_conv_channels=8)"
  env_kwargs:
    agent_id: true         # one-hot UAV index in the observation: docs/environment.md, "Readings of the paper"
    gcla: true
    ascent_steps: 4        # as ets_mappo.yml (docs/tuning.md, "GCLA's `ascent_steps`")

METS-v1:
  <<: *default
