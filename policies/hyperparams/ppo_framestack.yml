# PPO on the last four observations (the Zoo's frame_stack: a VecFrameStack after VecNormalize), the cheapest memory
# there is, in RL Baselines3 Zoo's format:
#   python -m rl_zoo3.train --algo ppo --env SeqReach-panda-K2-NoHint-v0 --gym-packages seqreach_gym -conf hyperparams/ppo_framestack.yml
# The choice of the search on validation episodes (benchmarks/rl_search.py, group 'frame-stack';
# results/rl-search/search.md) among PPO's own five candidates with four frames: every one scored at most 0.022 at
# 300k env steps on NoHint at K = 2, all within the rule's 0.05 of the best, and the rule takes the fastest of those.
default:
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_envs: 16
  normalize: true
  n_steps: 128
  batch_size: 256
  gamma: 0.99
  frame_stack: 4
  env_kwargs:
    reward_type: dense
