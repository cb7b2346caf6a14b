"""The paper's reproduction (``python -m baselines.experiment1|2|3|reproduce``) and the
sensitivity of its claims to its readings (``python -m baselines.sensitivity``).

- ``experiments`` turns a command line into the paper's runs (one per experiment,
  configuration and seed) and hands them to the run machinery of :mod:`baselines.tabular`,
  which trains what ``--out`` lacks and saves each run as it finishes.
- ``report`` reads every finished run and writes the CSV files, the figures (``plots``) and
  ``report.md``.
- ``sensitivity`` re-tests the paper's claims under every reading of the paper left open.
"""
