"""RescueVectorEnv: exact cases (shapes, autoreset, seeding, errors) and the strategy of
random static scenario batches that tests/vector/test_vector_differential.py runs against the
ParallelEnv."""

from __future__ import annotations

import numpy as np
import pytest

from hadq_env import Event, Scenario, rescue_v0, scenarios
from hadq_env.vector import RescueVectorEnv

# ---------------------------------------------------------------------- exact unit tests

CORRIDOR = """
H..@
....
"""


def _corridor(**fields: object) -> Scenario:
    return Scenario.from_ascii(CORRIDOR, **fields)


def test_shapes_and_dtypes() -> None:
    for mode, shape, dtype in [
        ("position", (3, 2), np.int64),
        ("position_targets", (3, 2), np.int64),
        ("flat", (3, 2, 9 * 100), np.float32),
        ("grid", (3, 2, 9, 10, 10), np.float32),
    ]:
        vec = RescueVectorEnv("experiment2", 3, obs_mode=mode)
        obs, infos = vec.reset()
        out = vec.step(np.zeros((3, 2), np.int64))
        for o in (obs, out[0]):
            assert o.shape == shape, mode
            assert o.dtype == dtype, mode
            assert vec.observation_space.contains(o), mode
        assert out[1].shape == (3, 2)
        assert out[1].dtype == np.float32
        assert out[2].dtype == bool
        assert out[3].dtype == bool
        assert out[2].shape == (3, 2)
        for inf in (infos, out[4]):
            assert inf["position"].shape == (3, 2, 2)
            assert inf["position"].dtype == np.int64
            assert inf["event"].shape == (3, 2)
            assert np.issubdtype(inf["event"].dtype, np.integer)
            assert inf["action_mask"].shape == (3, 2, 4)
            assert inf["action_mask"].dtype == np.int8
            assert inf["active"].shape == (3, 2)
            assert inf["active"].dtype == np.int8
            assert inf["layout"].tolist() == [[-1, -1]] * 3
    assert RescueVectorEnv("experiment2", 1).possible_agents == ["H_0", "M_0"]


def test_default_obs_mode_is_the_parallel_envs() -> None:
    vec = RescueVectorEnv("experiment2", 2, seed=0)
    par = rescue_v0.parallel_env("experiment2")
    assert vec.obs_mode == par.obs_mode == "flat"
    assert vec.single_observation_space == par.observation_space("H_0")
    obs, _ = vec.reset()
    p_obs, _ = par.reset(seed=0)
    assert obs.shape == (2, 2, 900)
    for i, agent in enumerate(par.possible_agents):
        assert np.array_equal(obs[0, i], p_obs[agent])


def test_egocentric_view_by_hand() -> None:
    """``view_radius=1``: the 3 x 3 window around each agent, cells off the grid walls; the
    ParallelEnv's arrays and space."""
    scn = Scenario.from_ascii("H..@\nM#h.", target_kinds={"h": {"clear_by": ["H", "M"]}}, shaping=0.0)
    vec = RescueVectorEnv(scn, 2, obs_mode="grid", view_radius=1)
    par = rescue_v0.parallel_env(scn, obs_mode="grid", view_radius=1)
    assert vec.single_observation_space == par.observation_space("H_0")
    assert vec.observation_space.shape == (2, 2, 7, 3, 3)
    # Channels: obstacles, exit, self, agents:H, agents:M, targets:h, visited.
    obs, _ = vec.reset()
    p_obs, _ = par.reset(seed=0)
    h = np.zeros((7, 3, 3), np.float32)  # H_0 at (0, 0): M_0 below it, the wall right of M
    h[0] = [[1, 1, 1], [1, 0, 0], [1, 0, 1]]
    h[2, 1, 1] = h[4, 2, 1] = 1.0
    m = np.zeros((7, 3, 3), np.float32)  # M_0 at (1, 0): H_0 above it
    m[0] = [[1, 0, 0], [1, 0, 1], [1, 1, 1]]
    m[2, 1, 1] = m[3, 0, 1] = 1.0
    for e in range(2):
        assert np.array_equal(obs[e, 0], h)
        assert np.array_equal(obs[e, 1], m)
    assert np.array_equal(p_obs["H_0"], h)
    assert np.array_equal(p_obs["M_0"], m)
    right, down = 3, 1
    for _ in range(2):  # H_0 walks to (0, 2); M_0 bumps into the border
        obs = vec.step(np.array([[right, down]] * 2))[0]
        p_obs = par.step({"H_0": right, "M_0": down})[0]
    h = np.zeros((7, 3, 3), np.float32)
    h[0] = [[1, 1, 1], [0, 0, 0], [1, 0, 0]]
    h[1, 1, 2] = h[2, 1, 1] = h[5, 2, 1] = 1.0  # the exit right of it, h below it; M_0 out of sight
    assert np.array_equal(obs[0, 0], h)
    assert np.array_equal(p_obs["H_0"], h)
    flat = RescueVectorEnv(scn, 1, obs_mode="flat", view_radius=1)
    assert flat.single_observation_space.shape == (7 * 9,)
    assert np.array_equal(flat.reset()[0][0, 1], m.ravel())


@pytest.mark.parametrize(
    "kwargs",
    [
        {"obs_mode": "position", "view_radius": 1},
        {"obs_mode": "position_targets", "view_radius": 0},
        {"obs_mode": "grid", "view_radius": -1},
        {"obs_mode": "flat", "view_radius": True},
        {"obs_mode": "grid", "view_radius": 1.5},
        {"obs_mode": "flat", "view_radius": "2"},
    ],
)
def test_view_radius_errors_are_the_parallel_envs(kwargs: dict) -> None:
    import re

    with pytest.raises(ValueError, match="view_radius") as par_error:
        rescue_v0.parallel_env("experiment2", **kwargs)
    with pytest.raises(ValueError, match=f"^RescueVectorEnv: {re.escape(str(par_error.value))}$"):
        RescueVectorEnv("experiment2", 1, **kwargs)


def test_view_radius_takes_numpy_integers() -> None:
    vec = RescueVectorEnv("experiment2", 1, obs_mode="grid", view_radius=np.int64(2))
    assert type(vec.view_radius) is int
    assert vec.view_radius == 2
    assert vec.single_observation_space.shape == (9, 5, 5)
    assert RescueVectorEnv("experiment2", 1).view_radius is None


def test_autoreset_next_step_after_termination() -> None:
    vec = RescueVectorEnv(_corridor(shaping=0.0), 2, obs_mode="position")
    obs, _ = vec.reset()
    assert obs.tolist() == [[0], [0]]
    right, up = 3, 0
    acts = np.array([[right], [up]])
    obs, rew, term, trunc, info = vec.step(acts)
    assert obs.tolist() == [[1], [0]]
    assert rew.tolist() == [[-1.0], [-50.0]]
    obs, rew, term, trunc, info = vec.step(acts)
    assert obs.tolist() == [[2], [0]]
    obs, rew, term, trunc, info = vec.step(acts)
    # env 0 reaches the exit: final observation, reward, terminated.
    assert obs.tolist() == [[3], [0]]
    assert rew.tolist() == [[100.0], [-50.0]]
    assert term.tolist() == [[True], [False]]
    assert not trunc.any()
    assert info["event"].tolist() == [[Event.EXIT], [Event.BUMP]]
    # Next step: env 0 ignores its action and resets (reward 0, not done, event NONE).
    obs, rew, term, trunc, info = vec.step(np.array([[7], [up]]))
    assert obs.tolist() == [[0], [0]]
    assert rew.tolist() == [[0.0], [-50.0]]
    assert not term.any()
    assert not trunc.any()
    assert info["event"].tolist() == [[Event.NONE], [Event.BUMP]]
    assert info["position"][0].tolist() == [[0, 0]]
    obs, rew, *_ = vec.step(acts)
    assert obs.tolist() == [[1], [0]]
    assert rew.tolist() == [[-1.0], [-50.0]]


def test_autoreset_after_truncation_and_done_agents_ignore_actions() -> None:
    scn = Scenario.from_ascii("H.M.@", max_cycles=3, shaping=0.0)
    vec = RescueVectorEnv(scn, 1, obs_mode="position")
    vec.reset()
    right = 3
    _, rew, term, _, _ = vec.step(np.array([[right, right]]))  # M moves to 3
    _, rew, term, _, _ = vec.step(np.array([[right, right]]))  # M exits, H moves to 2
    assert term.tolist() == [[False, True]]
    assert rew.tolist() == [[-1.0, 100.0]]
    obs, rew, term, trunc, info = vec.step(np.array([[0, -99]]))  # M is done: any action
    assert trunc.tolist() == [[True, False]]
    assert not term.any()
    assert rew.tolist() == [[-50.0, 0.0]]
    assert info["event"].tolist() == [[Event.BUMP, Event.INACTIVE]]  # M left in the step before
    assert info["action_mask"][0, 1].tolist() == [1, 0, 0, 0]  # one legal action, as off the grid
    obs, rew, term, trunc, info = vec.step(np.array([[42, 42]]))  # reset step: actions ignored
    assert obs.tolist() == [[0, 2]]
    assert not rew.any()
    assert not term.any()
    assert not trunc.any()
    assert vec.active.tolist() == [[True, True]]


def test_returned_arrays_are_not_changed_later() -> None:
    vec = RescueVectorEnv("experiment2", 4, obs_mode="flat")
    obs0, infos0 = vec.reset()
    snapshot = [obs0.copy(), *(v.copy() for v in infos0.values())]
    rng = np.random.default_rng(0)
    out = vec.step(rng.integers(0, 4, (4, 2)))
    kept = [out[0].copy(), *(v.copy() for v in out[4].values())]
    for _ in range(5):
        vec.step(rng.integers(0, 4, (4, 2)))
    assert all(np.array_equal(a, b) for a, b in zip([obs0, *infos0.values()], snapshot, strict=True))
    assert all(np.array_equal(a, b) for a, b in zip([out[0], *out[4].values()], kept, strict=True))
    out[0][:] = 0  # the caller may write into what it got
    assert vec.step(rng.integers(0, 4, (4, 2)))[0].any()


AGENT_MAJOR_CASES = [
    ("experiment2", "position"),
    ("experiment3", "position_targets"),
    ("experiment1", "flat"),
    ("aftershock", "position"),
    ("flood", "grid"),
]


def _twins(scenario: str, obs_mode: str, num_envs: int, max_cycles: int) -> list[RescueVectorEnv]:
    """Two equal vector envs, reset (``aftershock``, ``flood``: the example maps of the
    dynamic world and of agent types with capabilities)."""
    from hadq_env.scenarios import MAPS_DIR

    where = MAPS_DIR / f"{scenario}.toml" if scenario in ("aftershock", "flood") else scenario
    envs = [RescueVectorEnv(where, num_envs, obs_mode=obs_mode, seed=5, max_cycles=max_cycles) for _ in "ab"]
    for env in envs:
        env.reset()
    return envs


@pytest.mark.parametrize(("scenario", "obs_mode"), AGENT_MAJOR_CASES)
def test_step_agent_major_is_step_transposed(scenario: str, obs_mode: str) -> None:
    """Two envs fed the same actions, one through each step, across autoresets (max_cycles
    20), on the aftershock map the dynamic world and on the flood map terrain, passes and
    hidden targets."""
    env_major, agent_major = _twins(scenario, obs_mode, 6, 20)
    rng = np.random.default_rng(1)
    for _ in range(60):
        actions = rng.integers(0, env_major.n_actions, (6, env_major.n_agents))
        obs, rewards, terminated, truncated, _ = env_major.step(actions)
        obs_t, rewards_t, terminated_t, truncated_t, final_t = agent_major.step_agent_major(actions.T.copy())
        assert final_t is obs_t
        assert np.array_equal(np.swapaxes(obs_t, 0, 1), obs)
        assert rewards_t.dtype == np.float64
        assert np.array_equal(rewards_t.T.astype(np.float32), rewards)
        assert np.array_equal(terminated_t.T, terminated)
        assert np.array_equal(truncated_t.T, truncated)
    n = agent_major.n_agents
    with pytest.raises(ValueError, match=rf"shape \({n}, 6\) \(n_agents, num_envs\), got \(6, {n}\)"):
        agent_major.step_agent_major(np.zeros((6, n), np.int64))


@pytest.mark.parametrize(("scenario", "obs_mode"), AGENT_MAJOR_CASES)
def test_step_agent_major_resetting_ended_episodes_at_once_skips_the_reset_step(
    scenario: str, obs_mode: str
) -> None:
    """With ``reset_ended=True`` an ended episode's final observation comes beside the reset
    one, which ``step`` returns one call later; then both go on alike."""
    next_step, same_step = _twins(scenario, obs_mode, 1, 12)
    rng = np.random.default_rng(2)
    ended = 0
    for _ in range(80):
        actions = rng.integers(0, next_step.n_actions, (1, next_step.n_agents))
        obs, rewards, terminated, truncated, _ = next_step.step(actions)
        obs_t, rewards_t, terminated_t, truncated_t, final_t = same_step.step_agent_major(
            actions.T.copy(), reset_ended=True
        )
        assert np.array_equal(np.swapaxes(final_t, 0, 1), obs)
        assert np.array_equal(rewards_t.T.astype(np.float32), rewards)
        assert np.array_equal(terminated_t.T, terminated)
        assert np.array_equal(truncated_t.T, truncated)
        if not next_step.active.any():  # the episode ended: step() resets in its next call
            obs = next_step.step(actions)[0]
            ended += 1
        assert np.array_equal(np.swapaxes(obs_t, 0, 1), obs)
    assert ended >= 3


def test_seeding_and_determinism() -> None:
    a = RescueVectorEnv("experiment2", 5, obs_mode="position", seed=3)
    b = RescueVectorEnv("experiment2", 5, obs_mode="position", seed=3)
    c = RescueVectorEnv("experiment2", 5, obs_mode="position", seed=4)
    sa, sb, sc = a.action_space.sample(), b.action_space.sample(), c.action_space.sample()
    assert sa.shape == (5, 2)
    assert np.array_equal(sa, sb)
    assert not np.array_equal(sa, sc)
    a.reset(seed=11)
    c.reset(seed=11)
    assert np.array_equal(a.action_space.sample(), c.action_space.sample())
    rng = np.random.default_rng(1)
    plan = rng.integers(0, 4, (50, 5, 2))
    runs = []
    for env in (a, c):
        env.reset()
        runs.append([env.step(acts)[1] for acts in plan])
    assert all(np.array_equal(x, y) for x, y in zip(*runs, strict=True))


def test_batch_of_target_counts_pads_targets() -> None:
    scns = [scenarios.experiment3(n_targets=n, layout_seed=n) for n in (2, 5, 8)]
    vec = RescueVectorEnv(scns, 3, obs_mode="position_targets")
    assert vec.n_targets_max == 9  # 8 random targets plus the joint x
    assert vec.single_observation_space.n == 100 * 2**9
    obs, _ = vec.reset()
    for e, s in enumerate(scns):
        par = rescue_v0.parallel_env(s, obs_mode="position_targets")
        p_obs, _ = par.reset()
        assert obs[e].tolist() == [int(p_obs[a]) for a in par.possible_agents]


def test_bad_input_is_a_clear_error() -> None:
    vec = RescueVectorEnv("experiment2", 2, obs_mode="position")
    vec.reset()
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((2, 3), np.int64))
    with pytest.raises(ValueError, match="integers"):
        vec.step(np.zeros((2, 2), np.float64))
    with pytest.raises(ValueError, match=r"agent 'M_0' in env 1 is out of range: 4"):
        vec.step(np.array([[0, 0], [0, 4]]))
    with pytest.raises(ValueError, match=r"agent 'M_0' in env 0 is out of range: -1"):
        vec.step_agent_major(np.array([[0, 0], [-1, 0]]))  # (n_agents, num_envs)
    with pytest.raises(ValueError, match="num_envs"):
        RescueVectorEnv("experiment2", 0)
    with pytest.raises(ValueError, match="obs_mode"):
        RescueVectorEnv("experiment2", 1, obs_mode="rgb")
    with pytest.raises(ValueError, match="one per env"):
        RescueVectorEnv(["experiment2"] * 2, 3)
    with pytest.raises(ValueError, match=r"differs from 'experiment2' in max_cycles; a batch"):
        RescueVectorEnv([scenarios.experiment2(), scenarios.experiment2().replace(max_cycles=7)], 2)
    with pytest.raises(TypeError, match="bogus"):
        RescueVectorEnv("experiment2", 1, bogus=1)
    spawn = {"kind": "spawn", "at": 3, "target": "h"}
    join = {"kind": "join", "at": 3, "agent_type": "H"}
    with pytest.raises(ValueError, match=r"differs from 'experiment2' in agent_type; a batch"):
        RescueVectorEnv([scenarios.experiment2(), scenarios.experiment2(events=(join,))], 2)
    flood = Scenario.from_toml(scenarios.MAPS_DIR / "flood.toml")
    with pytest.raises(ValueError, match=r"differs from 'flood' in hidden; a batch"):
        RescueVectorEnv([flood, flood.replace(hidden_targets=False)], 2)
    with pytest.raises(ValueError, match=r"differs from 'flood' in type_passes; a batch"):
        RescueVectorEnv([flood, flood.replace(agent_types={**flood.agent_types, "D": {"passes": ["#"]}})], 2)
    with pytest.raises(ValueError, match="roster must be one of dynamic, fixed; got 'static'"):
        RescueVectorEnv("experiment2", 1, roster="static")
    with_events = RescueVectorEnv("experiment2", 1, obs_mode="position", events=(spawn,))
    with_events.reset()
    with pytest.raises(ValueError, match=r"agent 'H_0' in env 0 is out of range: 9"):
        with_events.step(np.array([[9, 0]]))


def test_step_before_reset_is_an_error_as_in_the_parallel_env() -> None:
    """Construction draws the first episodes (from ``seed``) but does not start them: as
    the ParallelEnv and Gymnasium's vector envs, the first call is ``reset()``."""
    par = rescue_v0.parallel_env("experiment2")
    with pytest.raises(ValueError, match=r"step\(\) before reset\(\)"):
        par.step({"H_0": 0, "M_0": 0})
    vec = RescueVectorEnv("experiment2", 2, seed=0)
    with pytest.raises(
        ValueError, match=r"^RescueVectorEnv\.step: step\(\) before reset\(\) \(reset\(\) was not called\)$"
    ):
        vec.step(np.zeros((2, 2), np.int64))
    with pytest.raises(
        ValueError, match=r"^RescueVectorEnv\.step_agent_major: step_agent_major\(\) before reset\(\)"
    ):
        vec.step_agent_major(np.zeros((2, 2), np.int64))
    obs, _ = vec.reset()
    twin = RescueVectorEnv("experiment2", 2, seed=0)
    assert np.array_equal(obs, twin.reset()[0])  # the refused steps changed nothing
    out = vec.step(np.zeros((2, 2), np.int64))
    assert np.array_equal(out[0], twin.step(np.zeros((2, 2), np.int64))[0])


def test_leaving_through_the_open_exit_is_no_swap_with_the_agent_on_it() -> None:
    # M waits on the closed exit; H clears the last target, then they trade places:
    # H leaves the grid through the now open exit, so M is not blocked.
    scn = Scenario.from_ascii("M@H\n.h.", exit_requires_clear=True, shaping=0.0)
    vec = RescueVectorEnv(scn, 1, obs_mode="position")
    vec.reset()
    up, down, left, right = 0, 1, 2, 3
    _, _, _, _, info = vec.step(np.array([[right, down]]))
    assert info["event"].tolist() == [[Event.MOVE, Event.MOVE]]
    _, _, _, _, info = vec.step(np.array([[up, left]]))
    assert info["event"].tolist() == [[Event.BUMP, Event.CLEAR]]
    obs, rew, term, _, info = vec.step(np.array([[down, up]]))
    assert rew.tolist() == [[-1.0, 100.0]]
    assert info["event"].tolist() == [[Event.MOVE, Event.EXIT]]
    assert obs.tolist() == [[4, 1]]
    assert term.tolist() == [[False, True]]


def test_performance_doc_snippets_run() -> None:
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "performance.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "docs/performance.md has no python snippet"
    for i, code in enumerate(blocks):
        exec(compile(code, f"performance.md snippet {i}", "exec"), {"__name__": "__doc_snippet__"})


def test_render_as_gymnasiums_vector_envs() -> None:
    """``render_mode`` and ``metadata["render_modes"]`` as in Gymnasium's vector envs;
    ``render()`` is a tuple with one frame per env, as ``SyncVectorEnv``'s."""
    assert RescueVectorEnv.metadata["render_modes"] == ["rgb_array", "ansi"]
    assert RescueVectorEnv.metadata["render_fps"] == rescue_v0.parallel_env().metadata["render_fps"]
    vec = RescueVectorEnv("experiment2", 3, obs_mode="position", render_mode="rgb_array", seed=0)
    assert vec.render_mode == "rgb_array"
    vec.reset()
    frames = vec.render()
    assert isinstance(frames, tuple)
    assert [f.shape for f in frames] == [(400, 400, 3)] * 3
    assert all(f.dtype == np.uint8 for f in frames)
    par = rescue_v0.parallel_env("experiment2", render_mode="rgb_array")
    par.reset(seed=0)
    assert np.array_equal(frames[1], par.render())
    legend = RescueVectorEnv("experiment2", 1, render_mode="rgb_array", render_legend=True)
    legend.reset()
    assert legend.render()[0].shape == (400 + 64, 400, 3)
    text = RescueVectorEnv("experiment2", 2, render_mode="ansi")
    text.reset()
    par = rescue_v0.parallel_env("experiment2", render_mode="ansi")
    par.reset()
    assert text.render() == (par.render(), par.render())


def test_render_without_a_mode_warns_and_returns_none() -> None:
    vec = RescueVectorEnv("experiment2", 2)
    assert vec.render_mode is None
    vec.reset()
    with pytest.warns(UserWarning, match="without specifying a render_mode"):
        assert vec.render() is None


def test_bad_render_arguments_are_clear_errors() -> None:
    with pytest.raises(
        ValueError,
        match=r"^RescueVectorEnv: render_mode must be None or one of rgb_array, ansi; got 'human' \(a vector",
    ):
        RescueVectorEnv("experiment2", 1, render_mode="human")
    with pytest.raises(
        ValueError, match=r"^RescueVectorEnv: render_mode must be None or one of rgb_array, ansi; got 'rgb'$"
    ):
        RescueVectorEnv("experiment2", 1, render_mode="rgb")
    with pytest.raises(ValueError, match=r"^RescueVectorEnv: render_legend must be True or False, got 1$"):
        RescueVectorEnv("experiment2", 1, render_legend=1)
