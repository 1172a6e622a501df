# RecurrentPPO (the Zoo's 'ppo_lstm') on the SeqReach envs, in RL Baselines3 Zoo's format:
#   python -m rl_zoo3.train --algo ppo_lstm --env SeqReach-panda-K2-NoHint-v0 --gym-packages seqreach_gym -conf hyperparams/ppo_lstm.yml
# The policy is sb3-contrib's MlpLstmPolicy network with the suite's fast passes
# (policies.recurrent.LSTMSequencePolicy); the rest is ppo.yml's, so the recurrent agent differs
# from the feed-forward one by its memory only.
default:
  policy: 'policies.recurrent.LSTMSequencePolicy'
  n_timesteps: !!float 1e6
  n_envs: 16
  normalize: true
  n_steps: 128
  batch_size: 256
  gamma: 0.99
  env_kwargs:
    reward_type: dense
