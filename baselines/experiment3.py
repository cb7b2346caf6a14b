"""Paper Experiment 3: 2..8 random h+m targets, greedy reward per target.

``python -m baselines.experiment3 --help`` lists the options; outputs go to ``--out``
(see :mod:`baselines.paper.experiments` and :mod:`baselines.paper.report`).
"""

from __future__ import annotations

import sys

from baselines.paper.experiments import main

if __name__ == "__main__":
    sys.exit(main(["experiment3"], prog="python -m baselines.experiment3", description=__doc__))
