"""The ``rescue_v0`` factories (PettingZoo's ``parallel_env``, ``raw_env`` and ``env``).

The module's docstring is the env card, ``rescue_v0.md`` beside this file, read in at import
so that ``help(rescue_v0)`` shows it (PettingZoo's convention) from one source."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from pettingzoo import AECEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from hadq_env.env import RescueParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]

__doc__ = Path(__file__).with_name("rescue_v0.md").read_text(encoding="utf-8")

_Factory = TypeVar("_Factory", bound=Callable[..., Any])


def _takes_the_env_arguments(returns: str) -> Callable[[_Factory], _Factory]:
    """The keywords are written once, on ``RescueParallelEnv.__init__``: a factory passes
    ``*args, **kwargs`` on and shows that signature, so that ``help()`` and
    ``inspect.signature`` list every keyword with its default."""

    def mark(factory: _Factory) -> _Factory:
        signature = inspect.signature(RescueParallelEnv).replace(return_annotation=returns)
        factory.__signature__ = signature  # type: ignore[attr-defined]
        return factory

    return mark


@_takes_the_env_arguments("RescueParallelEnv")
def parallel_env(*args: Any, **kwargs: Any) -> RescueParallelEnv:
    """The rescue grid as a ParallelEnv. ``scenario`` is a preset name, a shipped map's name
    (``"aftershock"``, see :func:`hadq_env.scenarios.shipped_maps`), a ``.toml`` path or a
    :class:`Scenario`; other keywords override scenario fields (``max_cycles=100``)."""
    return RescueParallelEnv(*args, **kwargs)


@_takes_the_env_arguments("AECEnv")
def raw_env(*args: Any, **kwargs: Any) -> AECEnv:
    """The AEC version with no wrappers: PettingZoo's ``parallel_to_aec`` conversion, here
    checking each turn's action in the ``step()`` that passes it."""
    return _RescueAEC(parallel_env(*args, **kwargs))


@_takes_the_env_arguments("AECEnv")
def env(*args: Any, **kwargs: Any) -> AECEnv:
    """The AEC version, wrapped as PettingZoo's own envs are (order enforcing)."""
    return wrappers.OrderEnforcingWrapper(raw_env(*args, **kwargs))


class _RescueAEC(parallel_to_aec_wrapper):
    """PettingZoo's AEC conversion, which collects a cycle's actions and sends them in one
    parallel step at the last agent's turn; here each turn's action is checked at once, so
    a bad action raises in the ``step()`` that passes it, not at a later agent's turn. A
    done agent's turn takes ``None`` (PettingZoo's rule): anything else is a ValueError
    that says so, raised before the turn changes anything (the conversion's own check is a
    bare assertion after it has dropped the agent's pending action)."""

    env: RescueParallelEnv

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None:
                done = "terminated" if self.terminations[agent] else "truncated"
                raise ValueError(
                    f"action for agent {agent!r}, which is done ({done}): pass None for a done "
                    f"agent's turn (got {action!r})"
                )
        else:
            self.env._check_action(agent, action)
        super().step(action)
