# A2C hyperparameters, keyed by env id (see ppo.yml for the shared keys).
reflex_gym/ExploreGenerated-v0:
  n_timesteps: 40000
  n_envs: 2
  policy: MultiInputPolicy
  n_steps: 16
  learning_rate: 7.0e-4
  gamma: 0.9
  gae_lambda: 0.9
  ent_coef: 0.005
  policy_kwargs:
    net_arch: {pi: [64], vf: [64]}
    log_std_init: -0.5
  env_kwargs:
    world: generate:any,building  # rooms, corridor, hall or building, drawn equally often
    fidelity: kinematic       # the training fidelity: fast fidelity's plans, moves in closed form
    stop_on: [no_frontier]
  max_episode_steps: 30
  reward: {coverage_weight: 10.0, path_weight: 0.05, collision_penalty: 1.0, done_at: 0.95}
  interface: {size: 64, extent_m: 16.0, global_map: true, range_m: 8.0, snap: frontier}
  eval: {suite: heldout-small, every_steps: 8000, episodes: 9}
