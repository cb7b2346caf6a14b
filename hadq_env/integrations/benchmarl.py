"""BenchMARL: the tasks of :func:`~hadq_env.integrations.benchmarl_task` (one TorchRL
``PettingZooWrapper`` per world) and :func:`~hadq_env.integrations.benchmarl_vector_task`
(one batched env for all worlds). Imported only by those functions, so it imports BenchMARL
at its top. BenchMARL pickles the task of an experiment: each task pickles as its config."""

from __future__ import annotations

from typing import Any

from benchmarl.environments.pettingzoo.common import PettingZooClass

from hadq_env import rescue_v0
from hadq_env.integrations.torchrl import pettingzoo_wrapper, vector_env


class RescueTask(PettingZooClass):
    """BenchMARL's PettingZoo task over ``torchrl_env``: the config holds
    ``rescue_v0.parallel_env`` keywords."""

    def __reduce__(self) -> tuple[Any, ...]:
        return (RescueTask, ("rescue", dict(self.config)))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any) -> Any:
        config = dict(self.config)
        return lambda: pettingzoo_wrapper(rescue_v0.parallel_env(**config), device=device, seed=seed)

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_state(self) -> bool:  # state() is a (channels, rows, cols) grid; MLPs need flat
        return False

    def has_render(self, env: Any) -> bool:
        return False

    def max_steps(self, env: Any) -> int:
        return rescue_v0.parallel_env(**self.config).max_cycles

    @staticmethod
    def env_name() -> str:
        return "hadq_rescue"


class RescueVectorTask(PettingZooClass):
    """BenchMARL's PettingZoo task over the batched env (the config holds
    ``torchrl_vector_env`` keywords): its specs are read without the batch dimension, as
    BenchMARL's VMAS tasks read theirs."""

    def __reduce__(self) -> tuple[Any, ...]:
        return (RescueVectorTask, ("rescue_vector", dict(self.config)))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any) -> Any:
        config = dict(self.config)
        scenario = config.pop("scenario", "experiment2")
        return lambda: vector_env(scenario, num_envs, seed=seed, device=device, **config)

    def _group_entry(self, env: Any, key: str) -> Any:
        spec = env.full_observation_spec_unbatched.clone()
        for group in self.group_map(env):
            for other in set(spec[group].keys()) - {key}:
                del spec[group][other]
        return spec

    def observation_spec(self, env: Any) -> Any:
        return self._group_entry(env, "observation")

    def action_mask_spec(self, env: Any) -> Any:
        return self._group_entry(env, "action_mask")

    def info_spec(self, env: Any) -> Any:
        return None

    def action_spec(self, env: Any) -> Any:
        return env.full_action_spec_unbatched

    def state_spec(self, env: Any) -> Any:
        return None

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_state(self) -> bool:
        return False

    def has_render(self, env: Any) -> bool:
        return False

    def max_steps(self, env: Any) -> int:
        return int(env.venv.scenario.max_cycles)

    @staticmethod
    def env_name() -> str:
        return "hadq_rescue_vector"
