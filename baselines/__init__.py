"""Baselines for hadq-env, run from a checkout. The modules at this level are the commands:

- ``python -m baselines.experiment1`` / ``experiment2`` / ``experiment3``: the paper's three
  experiments with independent tabular Q-learners; ``python -m baselines.reproduce`` runs all
  three and writes the report; ``python -m baselines.sensitivity`` re-tests its claims.
- ``python -m baselines.scale`` / ``dynamic`` / ``ordered``: the studies beyond the paper;
  ``python -m baselines.all`` runs the reproduction and every study.
- ``python -m baselines.sb3_ppo`` / ``rllib_ppo`` / ``torchrl_ippo``: deep-RL training with
  Stable-Baselines3, Ray RLlib and TorchRL.
- ``python -m baselines.benchmark``: deep MARL reference results (IPPO, per-type IPPO,
  MAPPO, HAPPO beside random and tabular Q-learners) on a fixed task suite
  (:mod:`baselines.benchmark`).

Behind them are four packages. :mod:`baselines.tabular` holds the tabular learners and the one
run machinery (backends, process pool, store, statistics, command flow, CSV and provenance)
that :mod:`baselines.paper` (the reproduction and the sensitivity study) and
:mod:`baselines.studies` (scale, dynamic, ordered) are built on. :mod:`baselines.deep_rl` holds
the deep-RL training scripts and what they share. :mod:`baselines.cli`, the
dataclass-to-command-line bridge, serves all of them.
"""
