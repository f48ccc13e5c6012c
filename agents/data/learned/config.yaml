# The shipped policy (`reflex explore --agent learned`), trained with the command below
# (`--set env_kwargs.world=generate:rooms,corridor,obstacles,building` is what
# train/hyperparams/ppo.yml now says: `generate:any,building`)
algo: ppo
env_id: reflex_gym/ExploreGenerated-v0
hyperparams:
  n_timesteps: 40000
  n_envs: 2
  policy: MultiInputPolicy
  n_steps: 128
  batch_size: 64
  n_epochs: 6
  learning_rate: 0.0003
  gamma: 0.9
  gae_lambda: 0.9
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  policy_kwargs:
    net_arch:
      pi:
      - 64
      vf:
      - 64
    log_std_init: -0.5
  env_kwargs:
    world: generate:rooms,corridor,obstacles,building
    fidelity: kinematic
    stop_on:
    - no_frontier
  max_episode_steps: 30
  reward:
    coverage_weight: 10.0
    path_weight: 0.05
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
    every_steps: 8000
    episodes: 9
interface:
  size: 64
  extent_m: 16.0
  global_map: true
  range_m: 8.0
  snap: frontier
  map_resolution_m: 0.05
seed: 0
n_envs: 2
resumed_from: null
command: reflex train --seed 0 --set env_kwargs.world=generate:rooms,corridor,obstacles,building
  --out out/train/ppo-kin-bld --no-progress
started: '2026-12-16T23:48:13+00:00'
git_commit: 22a5f10632f91d7e1b19fa41aaecd58436a3a41a
versions:
  python: 3.11.7
  reflex_gym: 0.1.0
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.2.2
  numpy: 2.4.6
machine: x86_64, 2 cores
wall_time_s: 4671.3
timesteps: 40192
shipped:
  model: best_model.zip
  picked_at_timesteps: 8000
  picked_on: heldout-small (9 validation worlds), the best mean evaluation reward
    of 5 evaluations
