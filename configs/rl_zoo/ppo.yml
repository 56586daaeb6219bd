# RL Baselines3 Zoo hyperparameters (PPO) for the hover envs: the settings of
# configs/train_residual_tethered.toml and configs/train_residual_free.toml in RL Zoo's keys.
# Commands (train / enjoy / record_video): docs/clients.md.
#
# The env keywords (the [env] tables of those files) go on the command line, as --env-kwargs:
# rl_zoo3 2.9 passes an env_kwargs entry of this file to the training env only (the evaluation env
# gets the defaults, i.e. direct action mode, and record_video reads only the run's args.yml),
# whereas --env-kwargs reaches the training env, the evaluation env and, through the run's
# args.yml, enjoy and record_video. --env-kwargs replaces the env_kwargs below as a whole; the placeholder
# there makes a run without it stop at once (the env rejects the action_mode) instead of
# training on the defaults.
#
# Not translated: the free-flight config's critic_warmup_steps (a callback of agents/train_ppo.py),
# and its evaluation on 64 held-out winds (RL Zoo's EvalCallback: --eval-episodes episodes every
# --eval-freq steps, on the mean reward, its winds from --seed like the training env's).
# normalize: true is VecNormalize on observations and rewards with this gamma, as train_ppo.py.
# RL Zoo builds a DummyVecEnv of single envs (slower than train_ppo.py's batched env); pass
# --device cpu (an MLP policy gains nothing from a GPU).

TetheredHover-v0:
  env_kwargs:
    action_mode: "missing: pass --env-kwargs as in docs/clients.md"
  normalize: true
  n_envs: 64
  n_timesteps: !!float 5e6
  policy: "MlpPolicy"
  n_steps: 128        # 8,192 steps per update
  batch_size: 4096
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"

FreeHover-v0:
  env_kwargs:
    action_mode: "missing: pass --env-kwargs as in docs/clients.md"
  normalize: true
  n_envs: 64
  n_timesteps: !!float 4e6
  policy: "MlpPolicy"
  n_steps: 512        # every rollout holds whole 500-step episodes
  batch_size: 8192
  n_epochs: 3
  learning_rate: !!float 1e-4
  gamma: 0.99
  gae_lambda: 1.0     # Monte Carlo returns
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # the policy linear in the normalised observation (a correction of the controller's gains)
  policy_kwargs: "dict(net_arch=dict(pi=[], vf=[64, 64]), log_std_init=-3.0)"
