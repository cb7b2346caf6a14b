"""Paper Experiment 2: heterogeneous agents (own kind 10, partial help 4, joint x 10).

``python -m baselines.experiment2 --help`` lists the options; outputs go to ``--out``
(see :mod:`baselines.experiments` and :mod:`baselines.report`).
"""

from __future__ import annotations

import sys

from baselines.experiments import main

if __name__ == "__main__":
    sys.exit(main(["experiment2"], prog="python -m baselines.experiment2", description=__doc__))
