"""The tabular learners and the one run machinery every tabular command shares.

- ``qlearning``: the readable independent Q-learner (one run, top to bottom);
  ``vector_qlearning``: the same algorithm for many runs in lockstep on one vector env.
- ``runs``: the data passed around (``QConfig``, ``RunSpec``, ``RunResult``).
- ``backends``: how a list of specs becomes results (``scalar``, ``auto`` in
  ``auto_backend``, ``vector``, ``ray`` in ``ray_backend``).
- ``store``: saved runs in ``--out``; ``stats``: intervals over seeds.
- ``command``: the options, the training under a progress bar and the record of a call.

The commands built on it live beside this package: :mod:`baselines.paper` (the paper's
reproduction and the sensitivity study) and :mod:`baselines.studies` (the studies beyond the
paper).
"""
