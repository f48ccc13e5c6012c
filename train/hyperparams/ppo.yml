# PPO hyperparameters, keyed by env id (rl-baselines3-zoo style). `reflex train` reads the
# block of the env it trains on; --set KEY=VALUE overrides single entries.
reflex_gym/ExploreGenerated-v0:
  n_timesteps: 40000
  n_envs: 2                 # one env process per core of the reference machine
  policy: MultiInputPolicy  # SB3's CombinedExtractor: NatureCNN on the map images + the pose
  n_steps: 128              # per env: 256 transitions per update
  batch_size: 64
  n_epochs: 6
  learning_rate: 3.0e-4
  gamma: 0.9                # episodes are short (5-30 moves); credit over a few moves
  gae_lambda: 0.9
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  policy_kwargs:
    net_arch: {pi: [64], vf: [64]}
    log_std_init: -0.5      # starts near the mean action (0, 0): the nearest frontier goal
  env_kwargs:
    world: generate:any,building  # a new generated world per episode: rooms, corridor, hall or building
    fidelity: kinematic       # the training fidelity: fast fidelity's plans, moves in closed form
    stop_on: [no_frontier]
  max_episode_steps: 30
  reward:
    coverage_weight: 10.0   # per unit of coverage (0..1) gained
    path_weight: 0.05       # per metre driven
    collision_penalty: 1.0
    done_at: 0.95
  interface:
    size: 64
    extent_m: 16.0
    global_map: true
    range_m: 8.0
    snap: frontier
  eval:
    suite: heldout-small
    every_steps: 8000       # total env steps between evaluations
    episodes: 9
