# IPPO-LSTM: independent recurrent PPO, sb3-contrib's RecurrentPPO ("MlpLstmPolicy": an LSTM before the actor's and
# the critic's MLPs) on each UAV's flat observation, one policy shared by the UAVs (every VecEnv slot is a UAV), each
# slot's value from its own observation and LSTM state (no centralized critic). RL Zoo format: env-id keys, with a
# default. Table 1 gives: 2,000,000 env steps (x 3 UAVs = 6e6 agent-steps, docs/environment.md, "Protocol"), hidden
# size 64 (the MLPs and the LSTM), discount 0.99. Tuned on METS-v1 (docs/algorithms.md, "Tuning"): the learning rate,
# epochs, entropy coefficient and GAE lambda are the best trial of studies/ippo_lstm_v1.log (-optimize, 300,000
# agent-steps per trial, seed 7; the ippo studies' best too), confirmed over seeds 1-3 at 600,000 agent-steps
# (docs/tuning.md); the rest is zoo_configs/mappo.yml's values (the official MAPPO recipe's), in RecurrentPPO's
# keywords.
default: &default
  n_timesteps: !!float 6e6
  policy: MlpLstmPolicy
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
  policy_kwargs: "dict(net_arch=[64, 64], lstm_hidden_size=64)"  # Table 1: hidden 64 (LSTM, actor and critic)
  env_kwargs:
    agent_id: true         # one-hot UAV index (shared policy): docs/environment.md, "Readings of the paper"
    gcla: false

METS-v1:
  <<: *default
