"""BenchMARL (``[benchmarl]`` extra): ``hadq_env.integrations.benchmarl_task`` and MAPPO.

Run by ``.ci/stages/30-integrations`` in its own venv (torch kept at the CPU build by
``.ci/constraints/benchmarl.txt``):
``pytest -m integration tests/integration/test_benchmarl.py``.

BenchMARL 1.5 pins torchrl 0.11.1, whose ``PettingZooWrapper`` fails (``KeyError``) when an
agent leaves mid-episode with action masks and ``done_on_any=False``; BenchMARL does not
support agents leaving either. With ``roster="fixed"`` no agent leaves: episodes are whole.
"""

from __future__ import annotations

import pickle

import pytest

from hadq_env import rescue_v0, scenarios
from hadq_env.integrations import (
    benchmarl_task,
    benchmarl_vector_task,
    episode_returns,
    random_agent_policy,
    summarize,
)

pytestmark = pytest.mark.integration

CORRIDOR = scenarios.MAPS_DIR / "corridor.toml"


def test_task_groups_specs_and_pickling(corridor):
    task = benchmarl_task(scenario=corridor, roster="fixed")
    env = task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")()
    assert task.group_map(env) == {"H": ["H_0"], "M": ["M_0"]}
    assert task.max_steps(env) == 20
    assert task.supports_discrete_actions()
    assert not task.supports_continuous_actions()
    size = rescue_v0.parallel_env(corridor).observation_space("H_0").shape
    for group in ("H", "M"):
        assert task.observation_spec(env)[group, "observation"].shape == (1, *size)
        assert task.action_mask_spec(env)[group, "action_mask"].shape == (1, 4)
        assert task.action_spec(env)[group, "action"].space.n == 4
    assert task.state_spec(env) is None
    again = pickle.loads(pickle.dumps(task))
    assert type(again) is type(task)
    assert again.config == task.config


def test_mappo_trains_on_whole_episodes(tmp_path):
    """MAPPO for 2 000 frames on the corridor map; the greedy policy is then played by
    BenchMARL's own test env until every agent is done."""
    import torch
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    torch.manual_seed(0)
    torch.set_num_threads(1)
    config = ExperimentConfig.get_from_yaml()
    config.loggers = []
    config.render = False
    config.create_json = False
    config.save_folder = str(tmp_path)
    config.checkpoint_at_end = False
    config.max_n_frames = 2000
    config.on_policy_collected_frames_per_batch = 500
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_minibatch_size = 100
    config.on_policy_n_minibatch_iters = 4
    config.lr = 3e-3
    config.share_policy_params = False
    config.evaluation_interval = 2000
    config.evaluation_episodes = 1
    experiment = Experiment(
        task=benchmarl_task(scenario=CORRIDOR, roster="fixed"),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    experiment.run()
    assert experiment.total_frames == 2000

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = experiment.test_env.rollout(
            60, policy=experiment.policy, auto_cast_to_device=True, break_when_any_done=True
        )
    done = rollout["next", "done"].flatten().tolist()
    assert done[-1]  # one whole episode
    assert not any(done[:-1])
    learned = sum(rollout["next", group, "reward"].sum().item() for group in ("H", "M"))
    single = rescue_v0.parallel_env(CORRIDOR)
    uniform = summarize(episode_returns(single, random_agent_policy(single), episodes=5))["mean_return"]
    legal = summarize(episode_returns(single, random_agent_policy(single, legal_only=True), episodes=5))[
        "mean_return"
    ]
    print(f"benchmarl corridor: learned {learned}, random {uniform}, random legal {legal}")
    assert learned >= uniform + 500


def test_vector_task_groups_specs_and_pickling():
    """The batched task: BenchMARL reads the specs of one world (no batch dimension)."""
    task = benchmarl_vector_task(scenario=CORRIDOR, max_cycles=30)
    env = task.get_env_fun(num_envs=3, continuous_actions=False, seed=0, device="cpu")()
    assert env.batch_size == (3,)
    assert task.group_map(env) == {"H": ["H_0"], "M": ["M_0"]}
    assert task.max_steps(env) == 30
    size = rescue_v0.parallel_env(CORRIDOR).observation_space("H_0").shape
    for group in ("H", "M"):
        assert task.observation_spec(env)[group, "observation"].shape == (1, *size)
        assert list(task.observation_spec(env)[group].keys()) == ["observation"]
        assert task.action_mask_spec(env)[group, "action_mask"].shape == (1, 4)
        assert task.action_spec(env)[group, "action"].shape == (1,)
    assert task.state_spec(env) is None
    again = pickle.loads(pickle.dumps(task))
    assert type(again) is type(task)
    assert again.config == task.config


def test_mappo_trains_on_the_batched_env(tmp_path):
    """MAPPO for 2 000 frames on 10 worlds of the corridor map in one batched env; the
    greedy policy then plays BenchMARL's batched test env (2 worlds) for a whole episode."""
    import torch
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    torch.manual_seed(0)
    torch.set_num_threads(1)
    config = ExperimentConfig.get_from_yaml()
    config.loggers = []
    config.render = False
    config.create_json = False
    config.save_folder = str(tmp_path)
    config.checkpoint_at_end = False
    config.max_n_frames = 2000
    config.on_policy_collected_frames_per_batch = 500
    config.on_policy_n_envs_per_worker = 10
    config.on_policy_minibatch_size = 100
    config.on_policy_n_minibatch_iters = 4
    config.lr = 3e-3
    config.share_policy_params = False
    config.evaluation_interval = 2000
    config.evaluation_episodes = 2
    experiment = Experiment(
        task=benchmarl_vector_task(scenario=CORRIDOR),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    assert experiment.test_env.batch_size == (2,)
    experiment.run()
    assert experiment.total_frames == 2000

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = experiment.test_env.rollout(
            60, policy=experiment.policy, auto_cast_to_device=True, break_when_all_done=True
        )
    done = rollout["next", "done"][..., 0]
    assert done.any(-1).all()  # each world ended an episode
    first = done.int().argmax(-1)
    learned = [
        sum(rollout["next", group, "reward"][e, : first[e] + 1].sum().item() for group in ("H", "M"))
        for e in range(2)
    ]
    single = rescue_v0.parallel_env(CORRIDOR)
    uniform = summarize(episode_returns(single, random_agent_policy(single), episodes=5))["mean_return"]
    print(f"benchmarl batched corridor: learned {learned}, random {uniform}")
    assert learned[0] == learned[1]  # greedy play in a deterministic world
    assert learned[0] >= uniform + 500


def test_docs_example_runs(doc_examples, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(doc_examples("benchmarl")):
        exec(compile(code, f"integrations.md benchmarl example {i}", "exec"), {"__name__": "__doc_example__"})
