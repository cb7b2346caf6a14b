"""Every test runs headless: SDL and matplotlib get their dummy backends before any test
imports :mod:`hadq_env`. The helpers the tests share are in :mod:`tests.helpers`."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
