!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 2625
  - - chunk_length
    - 10
  - - clip_range
    - 0.2
  - - clip_range_vf
    - 0.2
  - - critic_epochs
    - 2
  - - critic_learning_rate
    - 0.0005
  - - critic_warmup_rollouts
    - 5
  - - ent_coef
    - 0.001
  - - env_kwargs
    - ego_agent_state: true
      ego_plan: true
      escape_cue_follow: 0
      gcla: false
      obs_type: ego_dict
      plan_escape_bonus: 0.1
      plan_sighting_bonus: 5
      reward_split: own
      scenario_ranges:
        map_side:
        - 15
        - 40
        n_uavs:
        - 2
        - 8
        step_factor:
        - 1.0
        - 2.0
        target_factor:
        - 0.5
        - 1.5
  - - gae_lambda
    - 0.95
  - - gamma
    - 0.99
  - - huber_delta
    - 10.0
  - - imitation_coef
    - 0.005
  - - imitation_epochs
    - 2
  - - imitation_learning_rate
    - 0.001
  - - imitation_rounds
    - 1
  - - imitation_smoothing
    - 0.1
  - - imitation_timesteps
    - 105000
  - - learning_rate
    - 0.0001
  - - max_grad_norm
    - 10.0
  - - n_envs
    - 21
  - - n_epochs
    - 5
  - - n_steps
    - 100
  - - n_timesteps
    - 1500000.0
  - - policy
    - MAPPOPolicy
  - - policy_kwargs
    - dict(net_arch=[64, 64])
  - - vf_coef
    - 1.0
