"""The experiment pipeline behind ``python -m baselines.experiment1|2|3|reproduce``.

How a call flows, module by module:

- ``experiments`` turns a command line into a list of ``runs.RunSpec`` (one per experiment,
  configuration and seed); ``command`` holds the options every experiment command shares.
- ``command.missing`` drops the runs ``store`` already holds; a backend (``backends``:
  ``scalar`` runs the readable learner of ``qlearning``, ``vector`` the batched one of
  ``vector_qlearning``, ``ray`` Ray tasks) turns the rest into ``runs.RunResult``, each saved by
  ``store`` as soon as it is yielded.
- ``report`` reads every finished run and writes the CSV files, the figures (``plots``) and
  ``report.md``, with intervals from ``stats``.
"""
