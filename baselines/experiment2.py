"""Paper Experiment 2: heterogeneous agents (own kind 10, partial help 4, joint x 10).

``python -m baselines.experiment2 --help`` lists the options; outputs go to ``--out``
(see :mod:`baselines.paper.experiments` and :mod:`baselines.paper.report`).
"""

from __future__ import annotations

import sys

from baselines.paper.experiments import main

if __name__ == "__main__":
    sys.exit(main(["experiment2"], prog="python -m baselines.experiment2", description=__doc__))
