# RecurrentPPO (the Zoo's 'ppo_lstm') on the SeqReach envs, in RL Baselines3 Zoo's format:
#   python -m rl_zoo3.train --algo ppo_lstm --env SeqReach-panda-K2-NoHint-v0 --gym-packages seqreach_gym -conf hyperparams/ppo_lstm.yml
# sb3-contrib's MlpLstmPolicy network with LSTMs of 64 for actor and critic (the stock 256 before issue 51) and the
# suite's fast passes (policies.recurrent.LSTMSequencePolicy), in 16 envs of 128 steps on the dense reward. The
# choice of the search on validation episodes (benchmarks/rl_search.py, group 'recurrent';
# results/rl-search/search.md): every candidate scored at most 0.022 at 300k env steps on NoHint at K = 2, all within
# the rule's 0.05 of the best, and the rule takes the fastest of those.
default:
  policy: 'policies.recurrent.LSTMSequencePolicy'
  n_timesteps: !!float 1e6
  n_envs: 16
  normalize: true
  n_steps: 128
  batch_size: 256
  gamma: 0.99
  policy_kwargs: "dict(lstm_hidden_size=64)"
  env_kwargs:
    reward_type: dense
