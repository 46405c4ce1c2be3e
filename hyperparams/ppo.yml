# rl-baselines3-zoo hyperparameters: what `forcetrack train` trains (train/rl/config.py:
# PPOConfig and EnvConfig's defaults; tests/test_rl_zoo.py checks that they agree).
#
#   python -m rl_zoo3.train --algo ppo --env forcetrack/TwoLinkWallResidual-v0 \
#       --gym-packages forcetrack.policies.residual -conf hyperparams/ppo.yml
#
# (--gym-packages imports the module that registers the id). The file ships in the wheel: from an
# install, -conf "$(python -c 'import forcetrack.train.locations as l; print(l.PPO_HYPERPARAMS)')"
#
# Differences that rl-zoo cannot express: `forcetrack train` zero-initializes the actor's mean
# layer (training starts exactly at a = 0, the tuned base) and steps the native vector env
# (rl-zoo: a DummyVecEnv of single envs, the same episodes, slower); its env seeds start at
# 100,000 (train.splits) and it validates on the validation set.
forcetrack/TwoLinkWallResidual-v0:
  n_envs: 64
  n_timesteps: !!float 1.2e+06
  policy: 'MlpPolicy'
  n_steps: 64
  batch_size: 512
  n_epochs: 10
  learning_rate: lin_0.0003
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  env_kwargs:
    agent_period: 20
    scope: contact
    end_on_release: true
    action_config:
      up: [2.0, 2.0, 1.5, 400.0, 1.0]
      down: [1.0, 4.0, 4.0, 4.0, 2.0]
      force_offset_limit: 0.0
      center: [1.9779014281411864, 0.2685607859165847, 1.195706318100692, 183.78787387938752, 0.5280419117488944]
      bandwidth_ratio: 1.0
      noise_gate_ratio: 1.0
    randomization:
      wall_stiffness: [300.0, 30000.0]
      wall_position: [0.98, 1.02]
      m1: null
      m2: [3.0, 4.5]
      friction_scale: [0.5, 2.0]
      force_noise_std: [0.0, 0.5]
      disturbance_scale: [0.0, 3.0]
      wall_friction: null
      wall_motion: null
      wall_stiffness_profile: null
    force_mean_range: [20.0, 80.0]
    force_amplitude_range: [0.0, 20.0]
