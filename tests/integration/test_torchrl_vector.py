"""TorchRL (``[torchrl]`` extra): ``torchrl_vector_env``, an ``EnvBase`` over RescueVectorEnv.

Run by ``.ci/stages/30-integrations`` in its own venv:
``pytest -m integration tests/integration/test_torchrl_vector.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hadq_env import Scenario, scenarios
from hadq_env.integrations import torchrl_vector_env
from hadq_env.vector import RescueVectorEnv

pytestmark = pytest.mark.integration

# Two H agents and one M on a 3 x 5 map: targets h (H clears) and m (M clears), short
# horizon, so that random play mixes exits, truncations and autoresets at different steps.
SMALL_MAP = """
H.h.@
.#...
HM.m.
"""


def small(**fields: object) -> Scenario:
    return Scenario.from_ascii(SMALL_MAP, shaping=0.0, **{"max_cycles": 7, **fields})


@pytest.mark.parametrize("obs_mode", ["flat", "grid", "position", "position_targets"])
def test_check_env_specs_and_layout(obs_mode):
    import torch
    from torchrl.envs.utils import check_env_specs

    env = torchrl_vector_env(small(), 5, obs_mode=obs_mode)
    assert env.batch_size == torch.Size([5])
    assert env.group_map == {"H": ["H_0", "H_1"], "M": ["M_0"]}
    check_env_specs(env, seed=0)
    td = env.reset()
    for group, n in (("H", 2), ("M", 1)):
        assert td[group, "action_mask"].shape == (5, n, 4)
        assert td[group, "mask"].shape == (5, n)
        assert env.full_action_spec[group, "action"].shape == (5, n)
        assert env.full_reward_spec[group, "reward"].shape == (5, n, 1)
        for key in ("done", "terminated", "truncated"):
            assert env.full_done_spec[group, key].shape == (5, n, 1)
    assert env.full_done_spec["done"].shape == (5, 1)
    expected = {
        "flat": (5, 2, 8 * 15),
        "grid": (5, 2, 8, 3, 5),
        "position": (5, 2),
        "position_targets": (5, 2),
    }
    assert td["H", "observation"].shape == expected[obs_mode]
    # H_0 at (0, 0), H_1 at (2, 0): up and left bump, so only down and right are legal.
    assert td["H", "action_mask"][0].tolist() == [[False, True, False, True], [True, False, False, True]]


@pytest.mark.parametrize(("obs_mode", "shape"), [("flat", (3, 2, 8 * 3 * 3)), ("grid", (3, 2, 8, 3, 3))])
def test_view_radius_and_render_mode_reach_the_vector_env(obs_mode, shape):
    env = torchrl_vector_env(small(), 3, obs_mode=obs_mode, view_radius=1, render_mode="rgb_array")
    assert env.observation_spec["H", "observation"].shape == shape  # the 3 x 3 window, not 3 x 5
    assert env.reset()["H", "observation"].shape == shape
    assert env.venv.view_radius == 1
    assert env.venv.render_mode == "rgb_array"
    frames = env.venv.render()
    assert len(frames) == 3
    assert frames[0].ndim == 3


def test_paper_map_passes_check_env_specs():
    from torchrl.envs.utils import check_env_specs

    env = torchrl_vector_env("experiment2", 3)
    assert env.group_map == {"H": ["H_0"], "M": ["M_0"]}
    check_env_specs(env, seed=0)


def test_steps_equal_rescue_vector_env_across_autoresets():
    """Random legal actions on 4 worlds for 60 steps: every observation, reward, per-agent
    and env-level done flag and action mask equals that of a RescueVectorEnv with one world
    per env, stepped by its own ``step`` (which spends one call on each autoreset)."""
    import torch
    from tensordict import TensorDict

    n_envs, steps = 4, 60
    env = torchrl_vector_env(small(), n_envs)
    twins = [RescueVectorEnv(small(), 1, obs_mode="flat") for _ in range(n_envs)]
    rows = {"H": [0, 1], "M": [2]}
    rng = np.random.default_rng(0)
    td = env.reset()
    twin_obs, twin_masks = [], []
    for twin in twins:
        obs, info = twin.reset()
        twin_obs.append(obs[0])
        twin_masks.append(info["action_mask"][0])
    term_so_far = np.zeros((n_envs, 3), bool)  # per agent, since its env's last reset
    trunc_so_far = np.zeros((n_envs, 3), bool)
    ends = 0
    for _ in range(steps):
        done_so_far = term_so_far | trunc_so_far
        for group, r in rows.items():
            assert td[group, "observation"].numpy().tolist() == np.stack(twin_obs)[:, r].tolist()
            assert (
                td[group, "action_mask"].numpy().tolist() == np.stack(twin_masks)[:, r].astype(bool).tolist()
            )
            assert td[group, "mask"].numpy().tolist() == (~done_so_far[:, r]).tolist()
        masks = np.stack(twin_masks).astype(bool)
        actions = np.array([[rng.choice(np.flatnonzero(m)) for m in env_masks] for env_masks in masks])
        td_in = TensorDict(
            {
                g: TensorDict({"action": torch.from_numpy(actions[:, r])}, [n_envs, len(r)])
                for g, r in rows.items()
            },
            [n_envs],
        )
        out, td = env.step_and_maybe_reset(td_in)
        nxt = out["next"]
        for e, twin in enumerate(twins):
            obs, rew, term, trunc, info = twin.step(actions[e : e + 1])
            term_so_far[e] |= term[0]
            trunc_so_far[e] |= trunc[0]
            for group, r in rows.items():
                assert nxt[group, "observation"][e].numpy().tolist() == obs[0, r].tolist()
                assert nxt[group, "reward"][e, :, 0].numpy().tolist() == rew[0, r].tolist()
                assert nxt[group, "terminated"][e, :, 0].numpy().tolist() == term_so_far[e, r].tolist()
                assert nxt[group, "truncated"][e, :, 0].numpy().tolist() == trunc_so_far[e, r].tolist()
                done = term_so_far[e, r] | trunc_so_far[e, r]
                assert nxt[group, "done"][e, :, 0].numpy().tolist() == done.tolist()
            ended = bool((term_so_far[e] | trunc_so_far[e]).all())
            assert bool(nxt["done"][e, 0]) == ended
            assert bool(nxt["terminated"][e, 0]) == bool(term_so_far[e].all())
            assert bool(nxt["truncated"][e, 0]) == (ended and not term_so_far[e].all())
            if ended:
                ends += 1
                obs, _, _, _, info = twin.step(np.zeros((1, 3), np.int64))  # the twin's reset step
                term_so_far[e] = trunc_so_far[e] = False
            twin_obs[e], twin_masks[e] = obs[0], info["action_mask"][0]
    assert ends >= n_envs  # several autoresets happened


def test_episode_flags_by_hand():
    """The corridor ``H....@`` / ``M.....``: H_0 exits at step 5 (terminated, +100), M_0
    at step 6; the env-level done comes with M_0, and the next observation is the start."""
    import torch
    from tensordict import TensorDict

    scn = Scenario.from_ascii("H....@\nM.....", shaping=0.0, max_cycles=20)
    env = torchrl_vector_env(scn, 2, obs_mode="position")
    td = env.reset()
    right, up = 3, 0
    plan = [(right, right)] * 5 + [(up, up)]
    for t, (h, m) in enumerate(plan):
        td.update(
            TensorDict(
                {
                    "H": TensorDict({"action": torch.tensor([[h], [h]])}, [2, 1]),
                    "M": TensorDict({"action": torch.tensor([[m], [m]])}, [2, 1]),
                },
                [2],
            )
        )
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        assert nxt["H", "terminated"][:, 0, 0].tolist() == [t >= 4] * 2
        assert nxt["M", "terminated"][:, 0, 0].tolist() == [t == 5] * 2
        assert nxt["done"][:, 0].tolist() == [t == 5] * 2
        if t == 4:
            assert nxt["H", "reward"][:, 0, 0].tolist() == [100.0, 100.0]
            assert nxt["H", "observation"][:, 0].tolist() == [5, 5]  # the exit cell
    assert nxt["M", "reward"][:, 0, 0].tolist() == [100.0, 100.0]
    assert nxt["truncated"][:, 0].tolist() == [False, False]
    # After the partial reset both agents are back at their start cells, flags cleared.
    assert td["H", "observation"][:, 0].tolist() == [0, 0]
    assert td["M", "observation"][:, 0].tolist() == [6, 6]
    assert td["done"][:, 0].tolist() == [False, False]
    assert td["M", "mask"][:, 0].tolist() == [True, True]


def test_truncation_at_the_horizon():
    env = torchrl_vector_env(small(max_cycles=2), 1, obs_mode="position")
    rollout = env.rollout(2, break_when_any_done=False)
    assert rollout["next", "done"][0, :, 0].tolist() == [False, True]
    assert rollout["next", "truncated"][0, :, 0].tolist() == [False, True]
    assert rollout["next", "terminated"][0, :, 0].tolist() == [False, False]


def test_partial_reset_of_a_running_env_is_refused():
    import torch

    env = torchrl_vector_env(small(), 3)
    td = env.reset()
    td = env.rand_step(td)
    td.set("_reset", torch.tensor([[False], [True], [False]]))
    with pytest.raises(ValueError, match="env 1 had not ended"):
        env.reset(td)


def test_the_dynamic_world_runs_with_the_vector_envs_masks():
    """The aftershock map (debris, spawns, a joiner, a recall): the specs hold, and after every
    step the masks are those of the vector env's state, legal moves only."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import check_env_specs

    env = torchrl_vector_env(scenarios.MAPS_DIR / "aftershock.toml", 3, seed=1, max_cycles=20)
    check_env_specs(env)
    rows = {g: [env.venv.possible_agents.index(a) for a in agents] for g, agents in env.group_map.items()}
    td = env.reset()
    rng = np.random.default_rng(0)
    for _ in range(45):
        masks = env.venv.action_masks().astype(bool)
        for g, r in rows.items():
            assert td[g, "action_mask"].numpy().tolist() == masks[:, r].tolist()
        actions = np.array([[rng.choice(np.flatnonzero(m)) for m in env_masks] for env_masks in masks])
        td_in = TensorDict(
            {
                g: TensorDict({"action": torch.from_numpy(actions[:, r])}, [3, len(r)])
                for g, r in rows.items()
            },
            [3],
        )
        _, td = env.step_and_maybe_reset(td_in)


def test_set_seed_reaches_the_vector_env():
    env = torchrl_vector_env(small(), 2)
    env.set_seed(11)
    env.reset()
    first = env.venv.action_space.sample().tolist()
    env.set_seed(11)
    env.reset()
    assert env.venv.action_space.sample().tolist() == first


def test_ppo_runs_on_the_batched_env():
    """TorchRL's own PPO pieces on 16 worlds of the paper's map: a masked categorical actor
    and a critic per group, its collector, GAE and ClipPPOLoss on the steps in which an
    agent acted; 3 200 frames, every loss finite and the weights moved."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule, TensorDictSequential
    from torchrl.collectors import Collector
    from torchrl.modules import MLP, MaskedCategorical, ProbabilisticActor
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    torch.manual_seed(0)
    env = torchrl_vector_env("experiment2", 16, seed=0)
    actors, losses = [], {}
    for group in env.group_map:
        n_obs = env.observation_spec[group, "observation"].shape[-1]
        net = MLP(in_features=n_obs, out_features=4, num_cells=[32])
        logits = TensorDictModule(net, [(group, "observation")], [(group, "logits")])
        actor = ProbabilisticActor(
            logits,
            in_keys={"logits": (group, "logits"), "mask": (group, "action_mask")},
            out_keys=[(group, "action")],
            distribution_class=MaskedCategorical,
            return_log_prob=True,
            log_prob_key=(group, "action_log_prob"),
        )
        value = MLP(in_features=n_obs, out_features=1, num_cells=[32])
        critic = TensorDictModule(value, [(group, "observation")], [(group, "state_value")])
        loss = ClipPPOLoss(actor_network=actor, critic_network=critic, entropy_coeff=0.01)
        loss.set_keys(
            reward=(group, "reward"),
            action=(group, "action"),
            sample_log_prob=(group, "action_log_prob"),
            value=(group, "state_value"),
            done=(group, "done"),
            terminated=(group, "terminated"),
            advantage=(group, "advantage"),
            value_target=(group, "value_target"),
        )
        loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
        actors.append(actor)
        losses[group] = loss
    params = [p for loss in losses.values() for p in loss.parameters()]
    before = [p.detach().clone() for p in params]
    optimizer = torch.optim.Adam(params, lr=1e-3)
    collector = Collector(
        env,
        TensorDictSequential(*actors),
        frames_per_batch=800,
        total_frames=3200,
        auto_register_policy_transforms=False,
    )
    frames = 0
    for data in collector:
        assert data.batch_size == (16, 50)
        frames += data.numel()
        for group, loss in losses.items():
            with torch.no_grad():
                loss.value_estimator(
                    data, params=loss.critic_network_params, target_params=loss.target_critic_network_params
                )
            alive = data[group][data[group, "mask"]]
            parts = loss(TensorDict({group: alive}, batch_size=alive.batch_size))
            total = parts["loss_objective"] + parts["loss_critic"] + parts["loss_entropy"]
            assert math.isfinite(total.item())
            optimizer.zero_grad()
            total.backward()
            optimizer.step()
    collector.shutdown()
    assert frames == 3200
    assert all(not torch.equal(a, b) for a, b in zip(before, params, strict=True))


def test_docs_example_runs(doc_examples, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(doc_examples("torchrl-vector")):
        name = f"integrations.md torchrl-vector example {i}"
        exec(compile(code, name, "exec"), {"__name__": "__doc_example__"})


def test_an_episode_that_ends_before_a_join_ends_for_every_agent():
    """H exits in the first step, so the episode ends (dynamic roster: nobody on the grid, the
    pending join of the second H dropped); that H never joined and has no flag of its own in
    the vector env, yet its group reports it truncated and the world done, and the next
    step plays the next episode."""
    scn = Scenario.from_ascii("H@", events=({"kind": "join", "at": 5, "agent_type": "H", "cell": [0, 0]},))
    env = torchrl_vector_env(scn, 1, obs_mode="position")
    rollout = env.rollout(2, break_when_any_done=False)
    assert rollout["next", "done"][0, :, 0].tolist() == [True, True]
    assert rollout["next", "H", "terminated"][0, 0, :, 0].tolist() == [True, False]
    assert rollout["next", "H", "truncated"][0, 0, :, 0].tolist() == [False, True]
