# PPO on the SeqReach envs, in RL Baselines3 Zoo's format:
#   python -m rl_zoo3.train --algo ppo --env SeqReach-panda-K2-Hint-v0 --gym-packages seqreach_gym -conf hyperparams/ppo.yml
# The Zoo reads 'default' for an env id it does not list, so this entry serves every arm, depth and
# flat view. It is the Zoo's usual PPO set-up (VecNormalize, 2048 transitions a rollout) on the env's
# dense reward, in 16 envs of 128 steps: the search that chose it, on validation episodes, is
# benchmarks/rl_search.py (results/rl-search/search.md).
default:
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_envs: 16
  normalize: true
  n_steps: 128
  batch_size: 256
  gamma: 0.99
  env_kwargs:
    reward_type: dense
