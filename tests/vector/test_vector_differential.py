"""RescueVectorEnv against the ParallelEnv, step for step: one batched engine, one semantics.

Random scenarios (non-square maps, 1-20 agents of 1-3 types, target kinds with joint needs,
every rule option, short horizons so that truncation and autoreset happen; then random world
events, ordered, timed and blocking kinds and level sets on top; agent types with terrain,
passes, sensing radii, hidden targets and needs per type) are stepped by a
RescueVectorEnv and by one ``rescue_v0.parallel_env`` per batched environment, in lockstep,
each fed different random actions (arbitrary integers for agents not in the episode), in
both rosters and every observation mode, ``flat`` and ``grid`` also egocentric (a random
``view_radius``, windows from one cell to wider than the map). Sub-env ``e`` of a batch
built with ``seed`` plays the episodes of a ParallelEnv reset with ``seed + e`` and then
without a seed. Every
observation, reward, flag and info agrees, across autoresets; the row of an agent that the
ParallelEnv does not report (dynamic roster) is the inactive row.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hadq_env import Event, Scenario, TargetKind, rescue_v0
from hadq_env.observations import OBS_MODES
from hadq_env.scenarios import MAPS_DIR
from hadq_env.vector import ROSTERS, RescueVectorEnv
from tests.vector.strategies import capability_scenarios, dynamic_scenarios, scenario_batches, view_radii

INFO_KEYS = ("position", "event", "action_mask", "active", "layout", "discovered")


def run_differential(
    scns: list[Scenario],
    obs_mode: str,
    roster: str,
    seed: int,
    action_seed: int,
    steps: int = 30,
    view_radius: int | None = None,
    render_mode: str | None = None,
    render_legend: bool = False,
) -> int:
    """Step both fronts ``steps`` times; returns how many episodes ended (autoresets).
    ``view_radius`` applies to ``flat`` and ``grid`` (ignored in the ``position`` modes).
    With a ``render_mode``, every environment's frame is compared too, after the reset and
    every step."""
    n_envs = len(scns)
    view_radius = view_radius if obs_mode in ("flat", "grid") else None
    drawing: dict[str, Any] = {"render_mode": render_mode, "render_legend": render_legend}
    try:
        vec = RescueVectorEnv(
            scns, n_envs, obs_mode=obs_mode, view_radius=view_radius, roster=roster, seed=seed, **drawing
        )
    except ValueError as err:
        # More than 16 target slots, or no valid draw of the first episode's layout.
        assume("position_targets" not in str(err) and "(layout " not in str(err))
        raise
    envs = [
        rescue_v0.parallel_env(s, obs_mode=obs_mode, view_radius=view_radius, roster=roster, **drawing)
        for s in scns
    ]
    if obs_mode in ("flat", "grid"):  # position_targets: a batch pads the targets to its largest count
        assert vec.single_observation_space == envs[0].observation_space(envs[0].possible_agents[0])
    try:
        par_out = [(*par.reset(seed=seed + e), None) for e, par in enumerate(envs)]
    except ValueError:
        assume(False)  # no valid layout drawn
    obs, infos = vec.reset()
    for e, (p_obs, p_infos, _) in enumerate(par_out):
        _compare(e, envs[e], obs_mode, (obs, None, None, None, infos), (p_obs, None, None, None, p_infos))
    if render_mode is not None:
        _compare_frames(vec, envs)
    rng = np.random.default_rng(action_seed)
    ended = 0
    for _ in range(steps):
        actions = rng.integers(0, vec.n_actions, (n_envs, vec.n_agents))
        for e, par in enumerate(envs):
            for i, agent in enumerate(par.possible_agents):
                if agent not in par.agents or not par.core_state.active[i]:
                    actions[e, i] = rng.integers(-5, 10)  # ignored, whatever it is
        try:
            out = vec.step(actions)
        except ValueError as err:  # no valid draw for a later episode's layout
            assume("(layout " not in str(err))
            raise
        for e, par in enumerate(envs):
            if not par.agents:
                ended += 1
                p_obs, p_infos = par.reset()
                zeros = dict.fromkeys(p_obs, 0.0)
                falses = dict.fromkeys(p_obs, False)
                _compare(e, par, obs_mode, out, (p_obs, zeros, falses, falses, p_infos))
                for reset_output in out[1:4]:  # reward 0, no flag in the reset step
                    assert not reset_output[e].any()
            else:
                acts = {a: int(actions[e, i]) for i, a in enumerate(par.possible_agents) if a in par.agents}
                _compare(e, par, obs_mode, out, par.step(acts))
        if render_mode is not None:
            _compare_frames(vec, envs)
    return ended


def _compare_frames(vec: RescueVectorEnv, envs: list[Any]) -> None:
    """``vec.render()`` is a tuple of every env's frame, each the ParallelEnv's."""
    frames = vec.render()
    assert isinstance(frames, tuple)
    assert len(frames) == len(envs)
    for e, par in enumerate(envs):
        frame = par.render()
        if isinstance(frame, str):
            assert frames[e] == frame, f"env {e}:\n{frames[e]}\n!=\n{frame}"
        else:
            assert frames[e].dtype == frame.dtype == np.uint8
            assert np.array_equal(frames[e], frame), f"env {e}"


def _compare(e: int, par: Any, obs_mode: str, vec_out: tuple[Any, ...], par_out: tuple[Any, ...]) -> None:
    obs, rewards, terms, truncs, infos = vec_out
    p_obs, p_rew, p_term, p_trunc, p_infos = par_out
    if par.roster == "fixed":
        assert list(p_obs) == par.possible_agents  # the fixed roster reports every agent
    state = par.core_state
    for i, agent in enumerate(par.possible_agents):
        where = f"env {e}, agent {agent}"
        if agent in p_obs:
            assert np.array_equal(obs[e, i], p_obs[agent]), where
            if rewards is not None:
                assert rewards[e, i] == np.float32(p_rew[agent]), where
                assert terms[e, i] == p_term[agent], where
                assert truncs[e, i] == p_trunc[agent], where
            info = p_infos[agent]
            for key in INFO_KEYS:
                assert np.array_equal(infos[key][e, i], info[key]), f"{where}, info {key}"
            continue
        # Not reported by the dynamic roster: the inactive row.
        cell = state.pos[i]
        if obs_mode == "position":
            assert obs[e, i] == cell, where
        elif obs_mode == "position_targets":
            assert obs[e, i] == cell + par.world.n_cells * (state.present & state.discovered), where
        else:
            assert not obs[e, i].any(), where
        if rewards is not None:
            assert rewards[e, i] == 0.0, where
            assert not terms[e, i], where
            assert not truncs[e, i], where
        assert infos["event"][e, i] == Event.INACTIVE, where
        assert infos["active"][e, i] == 0, where
        assert infos["position"][e, i].tolist() == list(divmod(cell, par.world.cols)), where
        assert infos["action_mask"][e, i].sum() == 1, where
        assert infos["layout"][e, i] == par.world.layout_index, where
        assert infos["discovered"][e, i] == 0, where


@pytest.mark.parametrize("roster", ROSTERS)
@pytest.mark.parametrize("obs_mode", OBS_MODES)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    batch=scenario_batches(),
    seed=st.integers(0, 2**31),
    action_seed=st.integers(0, 2**32 - 1),
    view_radius=view_radii(),
)
def test_static_world(
    obs_mode: str,
    roster: str,
    batch: tuple[list[Scenario], bool],
    seed: int,
    action_seed: int,
    view_radius: int | None,
) -> None:
    run_differential(batch[0], obs_mode, roster, seed, action_seed, view_radius=view_radius)


@pytest.mark.parametrize("roster", ROSTERS)
@pytest.mark.parametrize("obs_mode", ["position", "flat"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    batch=scenario_batches(agents=(6, 20), rows=(2, 5), cols=(3, 7), wall_one_in=12),
    seed=st.integers(0, 2**31),
    action_seed=st.integers(0, 2**32 - 1),
    view_radius=view_radii(),
)
def test_crowded_world(
    obs_mode: str,
    roster: str,
    batch: tuple[list[Scenario], bool],
    seed: int,
    action_seed: int,
    view_radius: int | None,
) -> None:
    """6-20 agents on maps of 6-35 cells: same-cell conflicts, swaps, chains, rotations and
    moves onto the exit happen in most steps."""
    run_differential(batch[0], obs_mode, roster, seed, action_seed, view_radius=view_radius)


@pytest.mark.parametrize("roster", ROSTERS)
@pytest.mark.parametrize("obs_mode", OBS_MODES)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    scn=dynamic_scenarios(),
    n_envs=st.integers(1, 3),
    seed=st.integers(0, 2**31),
    action_seed=st.integers(0, 2**32 - 1),
    view_radius=view_radii(),
)
def test_dynamic_world(
    obs_mode: str,
    roster: str,
    scn: Scenario,
    n_envs: int,
    seed: int,
    action_seed: int,
    view_radius: int | None,
) -> None:
    """World events (random lists), ordered, timed and blocking kinds, level sets."""
    run_differential([scn] * n_envs, obs_mode, roster, seed, action_seed, view_radius=view_radius)


@pytest.mark.parametrize("roster", ROSTERS)
@pytest.mark.parametrize("obs_mode", OBS_MODES)
@settings(max_examples=30, deadline=None)
@given(
    scn=capability_scenarios(),
    n_envs=st.integers(1, 3),
    seed=st.integers(0, 2**31),
    action_seed=st.integers(0, 2**32 - 1),
    view_radius=view_radii(),
)
def test_capability_scenarios(
    obs_mode: str,
    roster: str,
    scn: Scenario,
    n_envs: int,
    seed: int,
    action_seed: int,
    view_radius: int | None,
) -> None:
    """Terrain and passes per type, a drone over walls, hidden targets and discovery, needs
    per type, with events, rubble and team rewards on top."""
    run_differential([scn] * n_envs, obs_mode, roster, seed, action_seed, steps=40, view_radius=view_radius)


@pytest.mark.parametrize("obs_mode", ["position_targets", "flat"])
@settings(max_examples=25, deadline=None)
@given(
    scn=capability_scenarios(),
    needs=st.sampled_from([{"B": 1, "G": 1}, {"G": 1}, 1]),
    seed=st.integers(0, 2**31),
    action_seed=st.integers(0, 2**32 - 1),
    view_radius=view_radii(),
)
def test_capability_batches_mixing_needs(
    obs_mode: str, scn: Scenario, needs: Any, seed: int, action_seed: int, view_radius: int | None
) -> None:
    """A batch whose envs differ in a kind's ``needs`` (a mapping in one, a number or
    another mapping in the other)."""
    kind = TargetKind(("B", "G"), needs) if isinstance(needs, int) else TargetKind(needs=needs)
    other = scn.replace(target_kinds={**scn.target_kinds, "x": kind})
    run_differential(
        [scn, other, scn], obs_mode, "dynamic", seed, action_seed, steps=40, view_radius=view_radius
    )


@pytest.mark.parametrize(
    "name", ["aftershock.toml", "level_set.toml", "collapsed_building.toml", "stretcher.toml", "flood.toml"]
)
@pytest.mark.parametrize("roster", ROSTERS)
@pytest.mark.parametrize(("obs_mode", "view_radius"), [("position", None), ("grid", None), ("grid", 2)])
def test_example_scenarios(name: str, roster: str, obs_mode: str, view_radius: int | None) -> None:
    scn = Scenario.from_toml(MAPS_DIR / name).replace(max_cycles=25)  # several autoresets
    ended = run_differential(
        [scn] * 3, obs_mode, roster, seed=11, action_seed=5, steps=80, view_radius=view_radius
    )
    assert ended >= 3


@pytest.mark.parametrize(
    "name", ["aftershock.toml", "level_set.toml", "collapsed_building.toml", "stretcher.toml", "flood.toml"]
)
@pytest.mark.parametrize("roster", ROSTERS)
@pytest.mark.parametrize(
    ("render_mode", "render_legend"), [("rgb_array", False), ("ansi", False), ("rgb_array", True)]
)
def test_example_scenarios_render(name: str, roster: str, render_mode: str, render_legend: bool) -> None:
    """Every environment's frame is the ParallelEnv's, step for step across autoresets:
    debris and openings, spawns, joins and recalls, rubble, terrain and hidden targets."""
    scn = Scenario.from_toml(MAPS_DIR / name).replace(max_cycles=15)
    ended = run_differential(
        [scn] * 2,
        "position",
        roster,
        seed=3,
        action_seed=9,
        steps=40,
        render_mode=render_mode,
        render_legend=render_legend,
    )
    assert ended >= 2


@pytest.mark.parametrize("render_mode", ["rgb_array", "ansi"])
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    scn=st.one_of(dynamic_scenarios(), capability_scenarios()),
    roster=st.sampled_from(ROSTERS),
    seed=st.integers(0, 2**31),
    action_seed=st.integers(0, 2**32 - 1),
)
def test_random_worlds_render(
    render_mode: str, scn: Scenario, roster: str, seed: int, action_seed: int
) -> None:
    """Random dynamic and capability worlds, a batch of two: the frames of both fronts agree."""
    run_differential([scn] * 2, "position", roster, seed, action_seed, steps=20, render_mode=render_mode)
