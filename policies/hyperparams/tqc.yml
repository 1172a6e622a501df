# TQC with HER on the SeqReach goal view (the bare ids), in RL Baselines3 Zoo's format:
#   python -m rl_zoo3.train --algo tqc --env SeqReach-panda-K2-v0 --gym-packages seqreach_gym -conf hyperparams/tqc.yml
# The Zoo's own settings for FetchReach and PandaReach, on the env's sparse reward (Fetch's, on the
# active subgoal: a function of the two goals alone, so HER needs no infos at any K). The search on
# validation episodes at K = 1,
# benchmarks/rl_search.py (results/rl-search/search.md), chose SAC over it for the rl_targets rows.
default:
  policy: 'MultiInputPolicy'
  n_timesteps: !!float 1e5
  buffer_size: 1000000
  ent_coef: 'auto'
  batch_size: 256
  gamma: 0.95
  learning_rate: !!float 1e-3
  learning_starts: 1000
  normalize: true
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4)"
  policy_kwargs: "dict(net_arch=[64, 64], n_critics=1)"
  env_kwargs:
    reward_type: sparse
