"""Baselines for hadq-env, run from a checkout. The modules at this level are the commands:

- ``python -m baselines.experiment1`` / ``experiment2`` / ``experiment3``: the paper's three
  experiments with independent tabular Q-learners; ``python -m baselines.reproduce`` runs all
  three and writes the report.
- ``python -m baselines.sb3_ppo`` / ``rllib_ppo`` / ``torchrl_ippo``: deep-RL training with
  Stable-Baselines3, Ray RLlib and TorchRL.
- ``python -m baselines.benchmark``: deep MARL reference results (IPPO, per-type IPPO,
  MAPPO, HAPPO beside random and tabular Q-learners) on a fixed task suite
  (:mod:`baselines.benchmark`).

Behind them are two packages. :mod:`baselines.paper` is the experiment pipeline: the learners
(``qlearning``, ``vector_qlearning``), how runs are executed (``backends``, ``ray_backend``),
the data they pass (``runs``), the saved runs (``store``), statistics, plots, the report and
the experiments' definitions. :mod:`baselines.deep_rl` holds the training scripts and what
they share. :mod:`baselines.cli`, the dataclass-to-command-line bridge, serves both.
"""
