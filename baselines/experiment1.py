"""Paper Experiment 1: homogeneous agents (any agent clears h or m for 7).

``python -m baselines.experiment1 --help`` lists the options; outputs go to ``--out``
(see :mod:`baselines.paper.experiments` and :mod:`baselines.paper.report`).
"""

from __future__ import annotations

import sys

from baselines.paper.experiments import main

if __name__ == "__main__":
    sys.exit(main(["experiment1"], prog="python -m baselines.experiment1", description=__doc__))
