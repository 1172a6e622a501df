# SAC with HER on the SeqReach goal view (the bare ids), in RL Baselines3 Zoo's format:
#   python -m rl_zoo3.train --algo sac --env SeqReach-panda-K2-v0 --gym-packages seqreach_gym -conf hyperparams/sac.yml
# The Zoo's FetchReach/PandaReach HER settings (tqc.yml's, with SAC's critics), on the env's sparse
# reward: Fetch's, on the active subgoal, a function of the two goals alone, so HER relabels it without
# infos at every K (the sequence travels in the observation). The off-policy choice of the search on
# validation episodes at K = 1, benchmarks/rl_search.py (results/rl-search/search.md), which tried TQC
# beside it; n_timesteps is K = 1's budget (-n sets another).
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
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    reward_type: sparse
