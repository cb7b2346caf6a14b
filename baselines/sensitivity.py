"""The paper's three claims re-tested under every reading of the paper we could not settle.

``python -m baselines.sensitivity --help`` lists the options; the readings, the runs and the
report are :mod:`baselines.paper.sensitivity` (outputs in ``--out/sensitivity/``).
"""

from __future__ import annotations

import sys

from baselines.paper.sensitivity import main

if __name__ == "__main__":
    sys.exit(main())
