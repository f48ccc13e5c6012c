# PPO on Ray RLlib (`reflex train --engine rllib`), keyed by env id like the SB3 files. The
# env, reward and observation interface are those of ppo.yml; the keys under `rllib` are
# PPOConfig's own (training(), env_runners(), learners()), with RLlib's names.
reflex_gym/ExploreGenerated-v0:
  n_timesteps: 40000
  env_kwargs:
    world: generate:any,building  # rooms, corridor, hall or building, drawn equally often
    fidelity: kinematic       # the training fidelity: fast fidelity's plans, moves in closed form
    stop_on: [no_frontier]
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
  rllib:
    num_env_runners: 2          # env processes sampling in parallel (scale this on a cluster)
    num_envs_per_env_runner: 1
    num_learners: 0             # 0: the learner runs in the driver; >0: learner actors (GPUs)
    rollout_fragment_length: 64
    train_batch_size_per_learner: 256
    minibatch_size: 64
    num_epochs: 6
    lr: 3.0e-4
    gamma: 0.9
    lambda_: 0.9
    clip_param: 0.2
    entropy_coeff: 0.005
    vf_loss_coeff: 0.5
    fcnet_hiddens: [256, 128]   # RLlib's default MLP over the flattened observation
