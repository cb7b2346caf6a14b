"""The optional libraries of the package's extras, and what to install when one is missing.

A helper or command that needs a library outside the core dependencies asks for it here,
so that a missing one is a message naming the extra (``pip install "hadq-env[sb3]"``), not a
bare ``ModuleNotFoundError`` from deep inside a library call.
"""

from __future__ import annotations

import importlib

from gymnasium.error import DependencyNotInstalled

__all__ = ["DependencyNotInstalled", "command_requires", "require"]


def require(extra: str, what: str, *modules: str) -> None:
    """Import ``modules`` (in order, stopping at the first missing one); a missing one is a
    ``DependencyNotInstalled`` saying that ``what`` needs it and to install ``extra``."""
    for module in modules:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as err:
            name = (err.name or module).split(".")[0]  # the package to install, or its missing dependency
            raise DependencyNotInstalled(
                f'{what} needs {name}, which is not installed: run `pip install "hadq-env[{extra}]"`'
            ) from err


def command_requires(prog: str, extra: str, *modules: str) -> None:
    """:func:`require` for a command line: a missing library ends the command with the
    message and exit status 1, no traceback."""
    try:
        require(extra, prog, *modules)
    except DependencyNotInstalled as err:
        raise SystemExit(str(err)) from None
