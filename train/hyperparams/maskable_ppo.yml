# MaskablePPO (sb3-contrib) for the candidate-choosing policy (agents/candidates.py): the
# policy picks one of the k nearest frontier goals from per-candidate features (ground
# distance, the turn to face it, cluster size, predicted information gain, nearest flag)
# and the map images; the action mask hides goals the robot cannot drive to.
reflex_gym/ExploreGenerated-v0:
  n_timesteps: 40000
  n_envs: 2
  policy: MultiInputPolicy  # CNN on the map images, flattened candidates and pose
  n_steps: 128
  batch_size: 64
  n_epochs: 6
  learning_rate: 3.0e-4
  gamma: 0.9
  gae_lambda: 0.9
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  policy_kwargs:
    net_arch: {pi: [64], vf: [64]}
  env_kwargs:
    world: generate:any,building  # a new generated world per episode: rooms, corridor, hall or building
    fidelity: kinematic       # the training fidelity: fast fidelity's plans, moves in closed form
    stop_on: [no_frontier]
  max_episode_steps: 30
  reward:
    coverage_weight: 10.0
    path_weight: 0.05
    collision_penalty: 1.0
    done_at: 0.95
  interface:
    kind: candidates
    k: 8
    size: 64
    extent_m: 16.0
    global_map: true
    gain_range_m: 8.0
    order: cost  # the k cheapest by the frontier baseline's cost, its own choice flagged
  eval:
    suite: heldout-small
    every_steps: 8000
    episodes: 9
