"""The agent-scale study: N agents of K types on maps that grow with N, per-episode layouts.

``python -m baselines.scale --help`` lists the options; the map recipe, the runs and the
report are :mod:`baselines.studies.scale` (outputs in ``--out/scale/``).
"""

from __future__ import annotations

import sys

from baselines.studies.scale import main

if __name__ == "__main__":
    sys.exit(main())
