"""What several baseline tests share: calling a ``python -m baselines.X`` command in process."""

from __future__ import annotations

import runpy
import sys


def run_command(module: str, args: list[str]) -> None:
    """``python -m baselines.<module> <args>`` in this process (so that coverage and
    monkeypatches reach it); a non-zero exit status raises."""
    old = sys.argv
    sys.argv = [f"baselines.{module}", *args]
    try:
        runpy.run_module(f"baselines.{module}", run_name="__main__", alter_sys=True)
    except SystemExit as stop:
        if stop.code not in (0, None):
            raise
    finally:
        sys.argv = old
