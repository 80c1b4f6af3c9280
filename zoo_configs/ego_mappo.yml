# EGO-MAPPO: MAPPO on the ego observation with the known-obstacle masks, its critic per UAV on the team map and the
# UAV's own ego observation (docs/algorithms.md, "EGO-MAPPO"). Ours. One training flies every scenario of
# scenario_ranges (docs/environment.md, "Scenario ranges"): the env copies take the team sizes 2..8 in turn, and the
# copies of a size draw their map side (15..40, with the paper's densities of targets and obstacles and its steps
# per side), their targets (x 0.5..1.5) and their episode length (x 1..2) at every episode. The actor also reads the
# team plan (ego_plan: the greedy planner's scores of its nine moves, docs/environment.md, "The team's plan"), which
# follows the sightings (plan_sighting_bonus 5: a cell whose b rose at its last change is worth 5 bits more) and the
# escape cue (plan_escape_bonus 0.1 bits on each cell where a vanished target may stand, followed to the episode's
# end: escape_cue_follow 0). Before
# PPO it imitates the planner (105,000 agent-steps on top of n_timesteps, the target smoothed by 0.1), then 5
# rollouts train the critic alone; PPO then keeps a light imitation term (imitation_coef 0.005) beside Eq. 17, each
# UAV learning from its share of the reward (reward_split own). Its evaluations during training fly the default
# scenario (3 UAVs, 20 x 20, 50 steps, 10 targets).
default: &default
  n_timesteps: !!float 1.5e6
  policy: MAPPOPolicy
  n_envs: 21               # env copies: three teams of each size 2..8, 105 UAV slots
  n_steps: 100             # per slot and rollout
  batch_size: 2625         # agent-steps per minibatch (4 per rollout)
  n_epochs: 5
  critic_epochs: 2         # the critic steps in the first 2 passes only
  imitation_timesteps: 105000   # behaviour cloning of the greedy planner (one DAgger round), before PPO
  imitation_rounds: 1
  imitation_epochs: 2
  imitation_learning_rate: !!float 1e-3
  imitation_smoothing: 0.1      # the target's share spread over the other allowed moves
  imitation_coef: 0.005         # the imitation term beside Eq. 17 during PPO
  critic_warmup_rollouts: 5     # the first 5 rollouts train the critic only
  learning_rate: !!float 1e-4
  critic_learning_rate: !!float 5e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.001
  vf_coef: 1.0
  max_grad_norm: 10.0
  huber_delta: 10.0
  chunk_length: 10
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    gcla: false
    ego_plan: true          # the team plan's scores of the nine moves in the observation
    ego_agent_state: true   # the critic's state: the team map and the UAV's own ego observation
    reward_split: own       # each UAV learns from its share of the reward
    plan_sighting_bonus: 5  # the plan (and the imitation's labels) go for the sightings
    plan_escape_bonus: 0.1  # and for the escape cue's candidates
    escape_cue_follow: 0    # the cue follows a vanish to the episode's end
    scenario_ranges:
      n_uavs: [2, 8]
      map_side: [15, 40]
      target_factor: [0.5, 1.5]
      step_factor: [1.0, 2.0]

METS-v1:
  <<: *default
