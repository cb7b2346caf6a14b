"""HADQ in the open, dynamic world: one layout versus a level set, judged on unseen layouts
and with world events.

``python -m baselines.dynamic --help`` lists the options; the conditions, the runs and the
report are :mod:`baselines.studies.dynamic` (outputs in ``--out/dynamic/``).
"""

from __future__ import annotations

import sys

from baselines.studies.dynamic import main

if __name__ == "__main__":
    sys.exit(main())
