"""RescueVectorEnv against the ParallelEnv: the same rules, step for step.

The differential tests draw random scenarios (non-square maps, 1-4 agents of 1-3 types, or
6-20 agents crowded on maps of 6-35 cells, target kinds with joint needs, every rule
option, short horizons so that truncation and autoreset happen), run one ParallelEnv per
batched environment in lockstep with the vector env, each fed different random actions,
and assert that every reward, position, event, termination, truncation and observation
agrees, across autoresets.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hadq_env import Event, Scenario, rescue_v0, scenarios
from hadq_env.vector import RescueVectorEnv

TYPES = "HMQ"
KINDS = "hmqxy"


@st.composite
def scenario_batches(
    draw: st.DrawFn,
    *,
    agents: tuple[int, int] = (1, 4),
    rows: tuple[int, int] = (1, 5),
    cols: tuple[int, int] = (2, 6),
    wall_one_in: int = 6,
) -> tuple[list[Scenario], bool]:
    """A list of per-env scenarios: all the same, or (``True``) the same map and rules
    with different random targets and different kinds' ``clear_by``, ``needs`` and find
    rewards. About one free cell in ``wall_one_in`` becomes a wall."""
    n_rows = draw(st.integers(*rows))
    n_cols = draw(st.integers(*cols).filter(lambda c: c != n_rows))
    n_cells = n_rows * n_cols
    assume(n_cells - 1 >= agents[0])
    n_agents = draw(st.integers(agents[0], min(agents[1], n_cells - 1)))
    n_types = draw(st.integers(1, 3))
    agent_types = [draw(st.sampled_from(TYPES[:n_types])) for _ in range(n_agents)]
    n_targets = draw(st.integers(0, max(0, min(4, n_cells - n_agents - 1))))
    order = draw(st.permutations(range(n_cells)))
    grid = ["."] * n_cells
    grid[order[0]] = "@"
    for i, t in enumerate(agent_types):
        grid[order[1 + i]] = t
    target_kinds = [draw(st.sampled_from(KINDS)) for _ in range(n_targets)]
    for j, k in enumerate(target_kinds):
        grid[order[1 + n_agents + j]] = k
    for cell in order[1 + n_agents + n_targets :]:
        if draw(st.integers(1, wall_one_in)) == 1:
            grid[cell] = "#"
    text = "\n".join("".join(grid[r * n_cols : (r + 1) * n_cols]) for r in range(n_rows))
    present_types = sorted(set(agent_types))
    random_kinds = draw(st.lists(st.sampled_from(KINDS), max_size=2, unique=True))
    kind_names = sorted({*target_kinds, *random_kinds})

    def draw_kinds() -> dict[str, dict]:
        kinds = {}
        for k in kind_names:
            clear_by = draw(st.lists(st.sampled_from(present_types), min_size=1, unique=True))
            able = sum(1 for t in agent_types if t in clear_by)
            kinds[k] = {"clear_by": tuple(clear_by), "needs": draw(st.integers(1, min(able, 3)))}
        return kinds

    def draw_derive() -> dict[str, int]:
        return {
            "own_reward": draw(st.integers(1, 12)),
            "partial_reward": draw(st.integers(0, 6)),
            "joint_reward": draw(st.integers(1, 12)),
        }

    fields = {
        "target_kinds": draw_kinds(),
        "rewards": {
            "step": draw(st.integers(-3, 0)),
            "bump": draw(st.integers(-60, -1)),
            "collision": draw(st.integers(-20, 0)),
            "exit": draw(st.integers(0, 120)),
        },
        "shaping": draw(st.sampled_from([0.0, 1.0, 0.5])),
        "max_cycles": draw(st.integers(1, 12)),
        "allow_stay": draw(st.booleans()),
        "joint_payout": draw(st.sampled_from(["clear", "visit"])),
        "partial_once": draw(st.booleans()),
        "exit_requires_clear": draw(st.booleans()),
        "reward_mode": draw(st.sampled_from(["individual", "team"])),
        "random_targets": {k: 0 for k in random_kinds},
    }
    try:
        base = Scenario.from_ascii(text, **draw_derive(), **fields)
    except ValueError:
        assume(False)  # an unreachable exit or target: not a valid world
    n_envs = draw(st.integers(1, 4))
    if not draw(st.booleans()):
        return [base] * n_envs, False
    # Per env: other random targets, and other clear_by, needs and find rewards of the kinds.
    batch = []
    for _ in range(n_envs):
        counts = {k: draw(st.integers(0, 2)) for k in random_kinds}
        own = {**fields, "target_kinds": draw_kinds(), "random_targets": counts}
        try:
            batch.append(
                Scenario.from_ascii(text, **draw_derive(), **own, layout_seed=draw(st.integers(0, 50)))
            )
        except ValueError:
            assume(False)  # more random targets than free cells
    return batch, True


def _check_against(
    vec_out: tuple, envs: list, par_out: list, live_before: list[list[str]], reset_envs: set[int]
) -> None:
    """Compare one vector step with the per-env ParallelEnv results."""
    obs, rewards, terms, truncs, infos = vec_out
    for e, par in enumerate(envs):
        p_obs, p_rew, p_term, p_trunc, p_infos = par_out[e]
        for i, agent in enumerate(par.possible_agents):
            where = f"env {e}, agent {agent}"
            if agent in p_obs:
                assert np.array_equal(obs[e, i], p_obs[agent]), where
                assert rewards[e, i] == np.float32(p_rew[agent]), where
                assert terms[e, i] == p_term[agent], where
                assert truncs[e, i] == p_trunc[agent], where
                info = p_infos[agent]
                assert np.array_equal(infos["position"][e, i], info["position"]), where
                assert infos["event"][e, i] == info["event"], where
                assert np.array_equal(infos["action_mask"][e, i], info["action_mask"]), where
                assert infos["active"][e, i] == info["active"], where
                assert infos["layout"][e, i] == info["layout"], where
                assert infos["discovered"][e, i] == info["discovered"], where
            else:  # done earlier in this episode (it exited): nothing happens to it
                assert rewards[e, i] == 0.0, where
                assert not terms[e, i], where
                assert not truncs[e, i], where
                assert infos["event"][e, i] == Event.NONE, where
                assert infos["active"][e, i] == 0, where
        if e in reset_envs:
            assert not terms[e].any()
            assert not truncs[e].any()
            assert not rewards[e].any()
            assert (infos["event"][e] == Event.NONE).all()
            assert live_before[e] == []


def _run_differential(scns: list[Scenario], obs_mode: str, action_seed: int, steps: int = 30) -> None:
    """Step a RescueVectorEnv and one ParallelEnv per env in lockstep with the same random
    actions (arbitrary integers for done agents) and compare everything, across autoresets."""
    n_envs = len(scns)
    vec = RescueVectorEnv(scns, n_envs, obs_mode=obs_mode)
    envs = [rescue_v0.parallel_env(s, obs_mode=obs_mode) for s in scns]
    obs, infos = vec.reset()
    for e, par in enumerate(envs):
        p_obs, p_infos = par.reset()
        for i, agent in enumerate(par.possible_agents):
            assert np.array_equal(obs[e, i], p_obs[agent])
            assert np.array_equal(infos["position"][e, i], p_infos[agent]["position"])
            assert infos["event"][e, i] == Event.NONE
    rng = np.random.default_rng(action_seed)
    n_actions = vec.n_actions
    for _ in range(steps):
        actions = rng.integers(0, n_actions, (n_envs, vec.n_agents))
        # Done agents' actions must be ignored, whatever they are.
        for e, par in enumerate(envs):
            for i, agent in enumerate(par.possible_agents):
                if agent not in par.agents:
                    actions[e, i] = rng.integers(-5, 10)
        out = vec.step(actions)
        par_out, live_before, reset_envs = [], [], set()
        for e, par in enumerate(envs):
            live_before.append(list(par.agents))
            if not par.agents:
                reset_envs.add(e)
                p_obs, p_infos = par.reset()
                zeros = dict.fromkeys(p_obs, 0.0)
                falses = dict.fromkeys(p_obs, False)
                par_out.append((p_obs, zeros, falses, falses, p_infos))
            else:
                acts = {a: int(actions[e, par.possible_agents.index(a)]) for a in par.agents}
                par_out.append(par.step(acts))
        _check_against(out, envs, par_out, live_before, reset_envs)


@pytest.mark.parametrize("obs_mode", ["position", "position_targets", "flat"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(batch=scenario_batches(), action_seed=st.integers(0, 2**32 - 1))
def test_vector_env_matches_parallel_env(
    obs_mode: str, batch: tuple[list[Scenario], bool], action_seed: int
) -> None:
    _run_differential(batch[0], obs_mode, action_seed)


@pytest.mark.parametrize("obs_mode", ["position", "flat"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    batch=scenario_batches(agents=(6, 20), rows=(2, 5), cols=(3, 7), wall_one_in=12),
    action_seed=st.integers(0, 2**32 - 1),
)
def test_vector_env_matches_parallel_env_when_crowded(
    obs_mode: str, batch: tuple[list[Scenario], bool], action_seed: int
) -> None:
    """6-20 agents on maps of 6-35 cells: same-cell conflicts, swaps, chains, rotations and
    moves onto the exit happen in most steps."""
    _run_differential(batch[0], obs_mode, action_seed)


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
    vec = RescueVectorEnv(scn, 1)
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
    assert info["event"].tolist() == [[Event.BUMP, Event.NONE]]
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
]


def _twins(scenario: str, obs_mode: str, num_envs: int, max_cycles: int) -> list[RescueVectorEnv]:
    """Two equal vector envs, reset (``aftershock``: the example map of the dynamic world)."""
    from hadq_env.scenarios import MAPS_DIR

    where = MAPS_DIR / "aftershock.toml" if scenario == "aftershock" else scenario
    envs = [RescueVectorEnv(where, num_envs, obs_mode=obs_mode, seed=5, max_cycles=max_cycles) for _ in "ab"]
    for env in envs:
        env.reset()
    return envs


@pytest.mark.parametrize(("scenario", "obs_mode"), AGENT_MAJOR_CASES)
def test_step_agent_major_is_step_transposed(scenario: str, obs_mode: str) -> None:
    """Two envs fed the same actions, one through each step, across autoresets (max_cycles
    20) and, on the aftershock map, the core-stepped dynamic world."""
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
    a = RescueVectorEnv("experiment2", 5, seed=3)
    b = RescueVectorEnv("experiment2", 5, seed=3)
    c = RescueVectorEnv("experiment2", 5, seed=4)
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
    vec = RescueVectorEnv("experiment2", 2)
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
    with pytest.raises(ValueError, match=r"differs from 'experiment2' in n_targets; a dynamic batch"):
        RescueVectorEnv([scenarios.experiment2(), scenarios.experiment2(events=(spawn,))], 2)
    with pytest.raises(ValueError, match=r"agent 'H_0' in env 0 is out of range: 9"):
        RescueVectorEnv("experiment2", 1, events=(spawn,)).step(np.array([[9, 0]]))


def test_leaving_through_the_open_exit_is_no_swap_with_the_agent_on_it() -> None:
    # M waits on the closed exit; H clears the last target, then they trade places:
    # H leaves the grid through the now open exit, so M is not blocked.
    vec = RescueVectorEnv(Scenario.from_ascii("M@H\n.h.", exit_requires_clear=True, shaping=0.0), 1)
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

    text = (Path(__file__).resolve().parents[1] / "docs" / "performance.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "docs/performance.md has no python snippet"
    for i, code in enumerate(blocks):
        exec(compile(code, f"performance.md snippet {i}", "exec"), {"__name__": "__doc_snippet__"})
