"""Reproduce the paper: experiments 1, 2 and 3, then the CSV files, figures and report.

``python -m baselines.reproduce`` with its defaults trains every run (resuming from
``--out``), and writes ``report.md`` with the paper's claims tested (docs/reproduction.md).
"""

from __future__ import annotations

import sys

from baselines.paper.experiments import EXPERIMENTS, main

if __name__ == "__main__":
    sys.exit(main(list(EXPERIMENTS), prog="python -m baselines.reproduce", description=__doc__))
