"""The open, dynamic world (docs/rules.md): world events (spawn, debris, open, join, leave)
with their timing, waiting, eligibility and random-cell contract, and what every
observation, state and render shows of them. Exact rewards, events and positions on small
non-square maps."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from gymnasium.utils import seeding

from hadq_env import Event, Scenario, WorldEvent, rescue_v0
from hadq_env import core as core_rules
from hadq_env.env import RescueParallelEnv
from tests.helpers import DOWN, LEFT, RIGHT, UP, random_map

KINDS = {"h": {"clear_by": ("H",)}, "m": {"clear_by": ("M",)}}
FIND = {"find": {"H": {"h": 10, "m": 5}, "M": {"h": 5, "m": 10}}}


def make(text: str, *events: WorldEvent, obs_mode: str = "position", **fields: Any) -> RescueParallelEnv:
    """An env of ``text`` with ``events``; kinds ``h`` (cleared by H) and ``m`` (by M) for the
    types on the map, 10 for the own kind, 5 for partial help, no shaping."""
    types = [t for t in "HM" if t in text]
    fields.setdefault("shaping", 0.0)
    fields.setdefault("target_kinds", {k: v for k, v in KINDS.items() if k.upper() in types})
    fields.setdefault(
        "rewards",
        {"find": {t: {k: v for k, v in FIND["find"][t].items() if k.upper() in types} for t in types}},
    )
    roster = fields.pop("roster", "dynamic")
    scn = Scenario.from_ascii(text, events=list(events), **fields)
    return rescue_v0.parallel_env(scn, obs_mode=obs_mode, roster=roster, render_mode="ansi")


def step(env: RescueParallelEnv, **actions: int) -> tuple[Any, ...]:
    return env.step(actions)


def events_of(infos: dict[str, dict[str, Any]]) -> dict[str, Event]:
    return {a: info["event"] for a, info in infos.items()}


# ---------------------------------------------------------------------- spawn


def test_spawn_at_a_step_appears_in_that_steps_observation_and_can_be_cleared() -> None:
    env = make("H...\n.M.@", WorldEvent("spawn", at=1, target="h", cell=(0, 2)), obs_mode="position_targets")
    obs, _ = env.reset(seed=0)
    assert obs["H_0"] == 0  # the spawn slot (bit 0) is empty at reset
    assert env.observation_space("H_0").n == 8 * 2
    obs, rewards, *_ = step(env, H_0=RIGHT, M_0=LEFT)
    assert obs["H_0"] == 1 + 8  # bit 0 set: the target is present
    assert env.render() == ".Hh.\nM..@"
    obs, rewards, _, _, infos = step(env, H_0=RIGHT, M_0=UP)
    assert events_of(infos) == {"H_0": Event.CLEAR, "M_0": Event.MOVE}
    assert rewards == {"H_0": 10.0, "M_0": -1.0}
    assert obs["H_0"] == 2  # removed
    assert env.render() == "M.H.\n...@"


def test_spawn_on_a_fixed_cell_waits_while_an_agent_stands_there() -> None:
    env = make("H..\n.M@", WorldEvent("spawn", at=1, target="m", cell=(0, 1)))
    env.reset(seed=0)
    step(env, H_0=RIGHT, M_0=LEFT)  # H_0 onto (0, 1) in step 1: the spawn waits
    assert env.render() == ".H.\nM.@"
    assert env.core_state.waiting == [True]
    step(env, H_0=DOWN, M_0=UP)  # H_0 leaves (0, 1): the spawn applies at the end of step 2
    assert env.render() == "Mm.\n.H@"
    assert env.core_state.target_cell == [1]
    assert env.core_state.waiting == [False]


def test_spawn_with_a_rate_fires_at_most_count_times_on_cells_drawn_from_the_event_stream() -> None:
    spawn = WorldEvent("spawn", rate=0.5, count=2, target="h")
    env = make("H....\n....@", spawn, max_cycles=30)
    env.reset(seed=5)
    rng, _ = seeding.np_random(5)
    entropy = int(rng.integers(2**63))
    u = np.random.default_rng(np.random.SeedSequence(entropy)).random((1, 31, 2))
    fired: list[int] = []
    for t in range(1, 15):
        step(env, H_0=RIGHT if t % 2 else LEFT)
        state = env.core_state
        if u[0, t, 0] < 0.5 and len(fired) < 2:
            # Eligible: free, no agent, no present target, not the exit (9) or the start (0).
            taken = {0, 9, state.pos[0], *fired}
            eligible = [c for c in range(10) if c not in taken]
            fired.append(eligible[int(u[0, t, 1] * len(eligible))])
        assert state.target_cell == fired + [-1] * (2 - len(fired)), t
        assert state.present == (1 << len(fired)) - 1, t
    assert len(fired) == 2
    assert env.core_state.fired == [2]


# ---------------------------------------------------------------------- debris and open


def test_debris_makes_a_cell_an_obstacle_in_masks_observations_state_and_renders() -> None:
    env = make("H..#\n.M.@", WorldEvent("debris", at=1, cell=(0, 1)), obs_mode="grid", roster="fixed")
    _, infos = env.reset(seed=0)
    assert infos["H_0"]["action_mask"].tolist() == [0, 1, 0, 1]
    obs, rewards, _, _, infos = step(env, H_0=DOWN, M_0=RIGHT)
    assert infos["H_0"]["action_mask"].tolist() == [1, 0, 0, 1]
    assert obs["H_0"][0].tolist() == [[0, 1, 0, 1], [0, 0, 0, 0]]
    assert env.state()[0].tolist() == [[0, 1, 0, 1], [0, 0, 0, 0]]
    assert env.render() == ".#.#\nH.M@"
    _, rewards, _, _, infos = step(env, H_0=UP, M_0=UP)
    assert events_of(infos) == {"H_0": Event.MOVE, "M_0": Event.MOVE}
    _, rewards, _, _, infos = step(env, H_0=RIGHT, M_0=LEFT)
    assert events_of(infos) == {"H_0": Event.BUMP, "M_0": Event.BUMP}
    assert rewards == {"H_0": -50.0, "M_0": -50.0}


def test_debris_is_drawn_brown_and_an_opened_wall_white() -> None:
    from hadq_env import render

    env = make("H..#\n.M.@", WorldEvent("debris", at=1, cell=(0, 1)), WorldEvent("open", at=1, cell=(0, 3)))
    env.reset(seed=0)
    frame = render.rgb_array(env.world, env.core_state)
    assert frame[20, 140].tolist() == [0, 0, 0]  # the map's wall
    step(env, H_0=DOWN, M_0=RIGHT)
    frame = render.rgb_array(env.world, env.core_state)
    assert frame[20, 60].tolist() == list(render.DEBRIS_COLOUR)
    assert frame[20, 140].tolist() == list(render.BACKGROUND)
    assert env.render() == ".#..\nH.M@"


def test_open_frees_an_obstacle_and_open_on_a_free_cell_does_nothing() -> None:
    env = make("H#.\n..@", WorldEvent("open", at=2, cell=(0, 1)), WorldEvent("open", at=1, cell=(1, 0)))
    env.reset(seed=0)
    _, rewards, _, _, infos = step(env, H_0=RIGHT)
    assert infos["H_0"]["event"] is Event.BUMP
    assert env.render() == "H#.\n..@"
    assert env.core_state.fired == [0, 1]
    step(env, H_0=RIGHT)  # bumps again; the wall opens at the end of step 2
    assert env.render() == "H..\n..@"
    _, rewards, _, _, infos = step(env, H_0=RIGHT)
    assert infos["H_0"]["event"] is Event.MOVE
    assert rewards == {"H_0": -1.0}
    assert infos["H_0"]["position"].tolist() == [0, 1]


def test_random_open_picks_among_the_current_obstacles() -> None:
    env = make("H#.#\n...@", WorldEvent("open", rate=1.0, count=1))
    env.reset(seed=3)
    state = env.core_state
    draw = state.uniforms[0][1][1]
    step(env, H_0=DOWN)
    assert [1, 3][int(draw * 2)] in [c for c in (1, 3) if not env.core_state.obstacle[c]]
    assert sum(env.core_state.obstacle) == 1


def test_random_debris_never_cuts_a_target_the_exit_or_an_entry_cell_off() -> None:
    # Row 0 is a corridor from H to the exit; (1, 2) is a dead end. Debris at (0, 1), (0, 2) or
    # (0, 3) would cut the exit off from H_0; only (1, 2) is eligible.
    env = make("H...@\n##.##", WorldEvent("debris", rate=1.0, count=1))
    env.reset(seed=0)
    assert core_rules.debris_eligible(env.world, env.core_state) == [7]
    step(env, H_0=DOWN)
    assert env.render() == "H...@\n#####"


def test_random_debris_with_no_eligible_cell_is_skipped_and_does_not_count() -> None:
    env = make("H..@", WorldEvent("debris", rate=1.0, count=1), max_cycles=5)
    env.reset(seed=0)
    step(env, H_0=LEFT)
    assert env.core_state.fired == [0]
    assert env.render() == "H..@"


# ---------------------------------------------------------------------- join and leave


def test_join_at_reset_starts_with_the_others() -> None:
    env = make("H.M\n..@", WorldEvent("join", at=0, agent_type="H", cell=(1, 0)))
    obs, infos = env.reset(seed=0)
    assert env.possible_agents == ["H_0", "M_0", "H_1"]
    assert env.agents == ["H_0", "M_0", "H_1"]
    assert infos["H_1"]["event"] is Event.NONE
    assert obs["H_1"] == 3
    assert env.render() == "H.M\nH.@"


def test_join_in_a_step_gets_reward_0_and_event_join_and_enters_env_agents() -> None:
    env = make("H...\n.M.@", WorldEvent("join", at=2, agent_type="M"))
    env.reset(seed=0)
    assert env.possible_agents == ["H_0", "M_0", "M_1"]
    assert env.agents == ["H_0", "M_0"]
    _, rewards, *_ = step(env, H_0=DOWN, M_0=UP)
    assert list(rewards) == ["H_0", "M_0"]
    # M_1 enters at the first start cell of its type, (1, 1), which M_0 left in step 1.
    obs, rewards, terms, truncs, infos = step(env, H_0=DOWN, M_0=RIGHT)
    assert rewards == {"H_0": -50.0, "M_0": -1.0, "M_1": 0.0}
    assert infos["M_1"]["event"] is Event.JOIN
    assert int(infos["M_1"]["active"]) == 1
    assert terms["M_1"] is False
    assert truncs["M_1"] is False
    assert obs["M_1"] == 5
    assert env.agents == ["H_0", "M_0", "M_1"]
    assert env.render() == "..M.\nHM.@"
    _, rewards, _, _, infos = step(env, H_0=RIGHT, M_0=RIGHT, M_1=RIGHT)
    assert rewards == {"H_0": -1.0, "M_0": -1.0, "M_1": -1.0}  # a train: M_1 moves on, H_0 follows
    assert env.render() == "...M\n.HM@"


def test_join_waits_while_its_entry_cell_is_taken() -> None:
    env = make("HM.\n..@", WorldEvent("join", at=1, agent_type="H"))
    env.reset(seed=0)
    _, rewards, _, _, infos = step(env, H_0=DOWN, M_0=LEFT)  # M_0 onto H's start (0, 0)
    assert "H_1" not in rewards
    assert env.core_state.waiting == [True]
    _, rewards, _, _, infos = step(env, H_0=RIGHT, M_0=RIGHT)  # (0, 0) free again at the end
    assert infos["H_1"]["event"] is Event.JOIN
    assert infos["H_1"]["position"].tolist() == [0, 0]


def test_leave_by_id_truncates_in_the_dynamic_roster_and_keeps_the_steps_reward() -> None:
    env = make("H..\nM.@", WorldEvent("leave", at=1, agent="M_0"))
    env.reset(seed=0)
    _, rewards, terms, truncs, infos = step(env, H_0=RIGHT, M_0=LEFT)
    assert rewards == {"H_0": -1.0, "M_0": -50.0}
    assert infos["M_0"]["event"] is Event.LEAVE
    assert int(infos["M_0"]["active"]) == 0
    assert truncs == {"H_0": False, "M_0": True}
    assert terms == {"H_0": False, "M_0": False}
    assert env.agents == ["H_0"]
    assert env.render() == ".H.\n..@"


def test_leave_by_type_recalls_the_highest_numbered_agent_on_the_grid_not_joined_this_step() -> None:
    env = make(
        "H.H.\n...@",
        WorldEvent("join", at=1, agent_type="H", cell=(1, 0)),
        WorldEvent("leave", at=1, agent="H"),
    )
    env.reset(seed=0)
    assert env.possible_agents == ["H_0", "H_1", "H_2"]
    _, _, _, truncs, infos = step(env, H_0=RIGHT, H_1=DOWN)
    assert infos["H_2"]["event"] is Event.JOIN
    assert infos["H_1"]["event"] is Event.LEAVE
    assert truncs == {"H_0": False, "H_1": True, "H_2": False}
    assert env.agents == ["H_0", "H_2"]


def test_leave_of_an_agent_already_gone_does_nothing() -> None:
    env = make("H@\n..", WorldEvent("leave", at=2, agent="H_0"), max_cycles=5)
    env.reset(seed=0)
    _, _, terms, _, infos = step(env, H_0=RIGHT)
    assert infos["H_0"]["event"] is Event.EXIT
    assert terms == {"H_0": True}
    assert env.agents == []


def test_several_events_in_one_step_apply_in_the_order_of_events() -> None:
    # The spawn comes first and takes (0, 2); the debris on the same cell then waits.
    env = make(
        "H...\n...@",
        WorldEvent("spawn", at=1, target="h", cell=(0, 2)),
        WorldEvent("debris", at=1, cell=(0, 2)),
    )
    env.reset(seed=0)
    step(env, H_0=DOWN)
    assert env.render() == "..h.\nH..@"
    assert env.core_state.waiting == [False, True]


def test_no_event_fires_after_the_step_that_ends_the_episode() -> None:
    env = make("H@\n..", WorldEvent("spawn", at=1, target="h", cell=(1, 0)), max_cycles=3)
    env.reset(seed=0)
    step(env, H_0=RIGHT)  # the only agent exits in step 1: the episode ends
    assert env.core_state.present == 0
    assert env.core_state.fired == [0]
    env = make("H.\n.@", WorldEvent("debris", at=1, cell=(0, 1)), max_cycles=1)
    env.reset(seed=0)
    step(env, H_0=DOWN)  # truncated at step 1 = max_cycles
    assert env.core_state.obstacle[1] is False


def test_pending_joins_are_dropped_when_the_dynamic_roster_empties() -> None:
    env = make("H@\n..", WorldEvent("join", at=3, agent_type="H"), max_cycles=10)
    env.reset(seed=0)
    step(env, H_0=RIGHT)
    assert env.agents == []
    assert env.step({"H_0": 0, "H_1": 0}) == ({}, {}, {}, {}, {})


def test_same_seed_and_actions_give_the_same_episode_with_random_events() -> None:
    events = (
        WorldEvent("spawn", rate=0.3, count=3, target="h"),
        WorldEvent("debris", rate=0.2, count=4),
        WorldEvent("join", rate=0.2, count=2, agent_type="M"),
        WorldEvent("leave", rate=0.1, count=1, agent="H"),
        WorldEvent("open", rate=0.1, count=2, until=20),
    )

    def trace(seed: int) -> list[Any]:
        env = make("H.#...\n..M.#.\n.....@", *events, max_cycles=40, obs_mode="grid")
        out: list[Any] = [env.reset(seed=seed)[0]]
        rng = np.random.default_rng(0)
        while env.agents:
            result = env.step({a: int(rng.integers(4)) for a in env.agents})
            out.append((result[1], {a: i["event"] for a, i in result[4].items()}, env.render()))
        return out

    a, b = trace(11), trace(11)
    assert len(a) == len(b)
    assert all(str(x) == str(y) for x, y in zip(a[1:], b[1:], strict=True))
    assert str(trace(12)[1:]) != str(a[1:])


def test_event_stream_is_drawn_from_the_reset_seed_after_the_layout() -> None:
    env = make("H..\n..@", WorldEvent("spawn", rate=0.5, count=1, target="h"))
    env.reset(seed=9)
    rng, _ = seeding.np_random(9)
    entropy = int(rng.integers(2**63))
    expected = np.random.default_rng(np.random.SeedSequence(entropy)).random((1, 201, 2))
    assert np.array_equal(np.array(env.core_state.uniforms), expected)


@pytest.mark.parametrize("obs_mode", ["flat", "grid"])
def test_a_new_episode_forgets_the_last_ones_debris_and_spawns(obs_mode: str) -> None:
    env = make(
        "H..\n..@",
        WorldEvent("debris", at=1, cell=(0, 2)),
        WorldEvent("spawn", at=1, target="h", cell=(1, 0)),
        obs_mode=obs_mode,
    )
    first, _ = env.reset(seed=0)
    obs, _, _, _, infos = env.step({"H_0": RIGHT})
    assert not np.array_equal(obs["H_0"], first["H_0"])
    again, infos = env.reset(seed=0)
    assert np.array_equal(again["H_0"], first["H_0"])
    assert infos["H_0"]["action_mask"].tolist() == [0, 1, 0, 1]
    obs, _, _, _, infos = env.step({"H_0": RIGHT})
    assert infos["H_0"]["action_mask"].tolist() == [0, 1, 1, 0]  # the debris fell again


def test_random_debris_eligibility_matches_an_independent_reachability_check() -> None:
    """On random maps, a cell is eligible for random debris exactly when blocking it leaves
    every agent on the grid able to reach every present target and the exit it reached."""

    def reach(text_rows: int, cols: int, blocked: set[int], src: int, exit_cell: int) -> set[int]:
        seen, todo = {src}, [src]
        while todo:
            cell = todo.pop()
            if cell == exit_cell and cell != src:
                continue  # agents leave at the open exit
            r, c = divmod(cell, cols)
            for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                nxt = nr * cols + nc
                if 0 <= nr < text_rows and 0 <= nc < cols and nxt not in blocked and nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    rng = np.random.default_rng(1)
    checked = 0
    for trial in range(40):
        scn = Scenario.from_ascii(random_map(rng), events=[WorldEvent("debris", rate=1.0, count=1)])
        env = rescue_v0.parallel_env(scn, obs_mode="position")
        env.reset(seed=trial)
        world, state = env.world, env.core_state
        walls = {c for c in range(world.n_cells) if state.obstacle[c]}
        wanted = {state.target_cell[j] for j in range(world.n_targets) if (state.present >> j) & 1}
        wanted.add(world.exit_cell)
        agents = [state.pos[i] for i in range(world.n_agents) if state.on_grid[i]]
        before = [reach(world.rows, world.cols, walls, a, world.exit_cell) & wanted for a in agents]
        expected = [
            c
            for c in core_rules.spawn_eligible(world, state)
            if [reach(world.rows, world.cols, walls | {c}, a, world.exit_cell) & wanted for a in agents]
            == before
        ]
        assert core_rules.debris_eligible(world, state) == expected, trial
        checked += len(core_rules.spawn_eligible(world, state)) - len(expected)
    assert checked > 0  # some cells were refused because they would cut something off


def test_a_cut_cell_for_an_agent_beside_one_standing_on_the_exit() -> None:
    # An agent on the exit (a joiner that entered there) walks out of it, but nobody walks
    # through it: without cell (1, 1), H at (2, 1) reaches (0, 1)... only through the exit.
    scn = Scenario.from_ascii("#.\n.h\n@H\n#.\n#.", shaping=0.0)
    world = core_rules.World.from_scenario(scn)
    cell = {(r, c): r * 2 + c for r in range(5) for c in range(2)}
    sources = [cell[2, 0], cell[2, 1]]  # one agent on the exit, H beside it
    wanted = {cell[1, 0], cell[4, 1]}
    cut = core_rules.cut_cells(world, world.obstacle, sources, wanted)
    # (1, 1): H would lose (1, 0); (3, 1): both would lose (4, 1). (The wanted cells and the
    # agents' cells count as cut too, but debris never falls there.)
    assert cut - wanted - set(sources) == {cell[1, 1], cell[3, 1]}
