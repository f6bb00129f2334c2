# rl-baselines3-zoo hyperparameters (the format of rl_zoo3's own hyperparams/ppo.yml, keyed by env id).
#
#   python -m rl_zoo3.train --algo ppo --env AwesomeDog/Walk-v0 --gym-packages awesomedog_gym \
#       --conf-file hyperparams/ppo.yml --device cpu
#
# AwesomeDog/Walk-v0: the learned gait from scratch, the values of the project's own PPO gait
# config (awesomedog_gym/train/configs/gait_ppo.json: hyperparams, policy_kwargs, env; its
# n_envs and timesteps are the trainer's defaults, 2 and 200,000). tests/test_ecosystem.py fails
# when the two disagree, so edit both. The residual on the scripted gait (residual_ppo.json) needs
# the trainer (`awesomedog train residual`): its learning rate decays over the run, and the zoo
# would need a schedule string for it.
AwesomeDog/Walk-v0:
  n_envs: 2
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5)"
  env_kwargs:
    terrain: flat
    speed_range: [0.0, 0.6]
    turn_range: [-2.0, 2.0]
    amplitude_range: [1.0, 1.0]
    p_zero_speed: 0.1
    p_zero_turn: 0.5
