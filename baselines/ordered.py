"""Ordered and timed targets: do independent tabular Q-learners learn the order?

``python -m baselines.ordered --help`` lists the options; the maps, the runs and the report
are :mod:`baselines.studies.ordered` (outputs in ``--out/ordered/``).
"""

from __future__ import annotations

import sys

from baselines.studies.ordered import main

if __name__ == "__main__":
    sys.exit(main())
