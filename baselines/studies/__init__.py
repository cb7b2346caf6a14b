"""The studies beyond the paper, each a command of its own.

- ``scale`` (``python -m baselines.scale``): N agents of K types on maps that grow with N.
- ``dynamic`` (``python -m baselines.dynamic``): trained on one layout or a level set, judged
  on held-out layouts and with world events.
- ``ordered`` (``python -m baselines.ordered``): targets that need an order or a time window.
- ``study``: what they share, a training run judged by greedy episodes on other layouts
  (``StudySpec``, ``Evaluation``, ``evaluate``).

They train with the tabular learners and run machinery of :mod:`baselines.tabular`.
"""
