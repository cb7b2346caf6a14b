"""Baselines for hadq-env: the paper's independent tabular Q-learners and its three experiments.

Run from a checkout: ``python -m baselines.reproduce`` (all three experiments and the report),
or ``python -m baselines.experiment1`` / ``experiment2`` / ``experiment3``. The learner is
:mod:`baselines.qlearning`; how runs are executed is :mod:`baselines.backends`.
"""
