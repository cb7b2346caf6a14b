"""Agents that differ in what they can do (docs/rules.md, "Capabilities per agent type"):
terrain per type, drones over walls, hidden targets and their discovery, and needs per type,
on small non-square maps with exact rewards, events, masks and observations."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import pytest

from hadq_env import AgentType, Event, Scenario, TargetKind, rescue_v0
from hadq_env.scenarios import MAPS_DIR
from hadq_env.vector import RescueVectorEnv
from tests.helpers import DOWN, LEFT, RIGHT, STAY, UP, Runner

WATER = {"~": "water"}
BOAT = {"B": AgentType(passes=("~",))}


# ---------------------------------------------------------------------- passability


def test_a_type_bumps_into_terrain_it_does_not_pass_and_enters_terrain_it_does() -> None:
    run = Runner(
        """
        G~..
        .B..
        ...@
        """,
        terrain=WATER,
        agent_types=BOAT,
    )
    assert run.infos["G_0"]["action_mask"].tolist() == [0, 1, 0, 0]  # water to the right
    assert run.infos["B_0"]["action_mask"].tolist() == [1, 1, 1, 1]
    s = run.step(G_0=RIGHT, B_0=UP)
    assert s.event("G_0") is Event.BUMP
    assert s.pos("G_0") == (0, 0)
    assert s.event("B_0") is Event.MOVE
    assert s.pos("B_0") == (0, 1)
    assert s.rewards == {"G_0": -50.0, "B_0": -1.0}
    assert s.infos["B_0"]["action_mask"].tolist() == [0, 1, 1, 1]
    s = run.step(G_0=DOWN, B_0=RIGHT)  # the boat leaves the water onto a plain cell
    assert (s.pos("G_0"), s.pos("B_0")) == ((1, 0), (0, 2))
    assert s.infos["G_0"]["action_mask"].tolist() == [1, 1, 0, 1]


def test_a_drone_crosses_walls_and_debris_but_never_the_border_or_rubble_it_cannot_clear() -> None:
    run = Runner(
        """
        D#r..
        H....
        ....@
        """,
        agent_types={"D": AgentType(passes=("#",))},
        target_kinds={"r": TargetKind(("H",), blocking=True)},
        events=({"kind": "debris", "at": 0, "cell": [2, 1]},),
        allow_stay=True,
        rewards={"find": {"D": {"r": 0.0}}},
    )
    assert run.infos["D_0"]["action_mask"].tolist() == [0, 1, 0, 1, 1]
    s = run.step(D_0=RIGHT, H_0=STAY)  # into the wall
    assert (s.event("D_0"), s.pos("D_0"), s.rewards["D_0"]) == (Event.MOVE, (0, 1), -1.0)
    assert s.infos["D_0"]["action_mask"].tolist() == [0, 1, 1, 0, 1]  # rubble to the right
    s = run.step(D_0=UP, H_0=STAY)  # the border
    assert (s.event("D_0"), s.pos("D_0"), s.rewards["D_0"]) == (Event.BUMP, (0, 1), -50.0)
    s = run.step(D_0=RIGHT, H_0=STAY)  # rubble that only H clears
    assert (s.event("D_0"), s.pos("D_0"), s.rewards["D_0"]) == (Event.BUMP, (0, 1), -50.0)
    s = run.step(D_0=DOWN, H_0=STAY)
    s = run.step(D_0=DOWN, H_0=STAY)  # onto the debris that fell at reset
    assert (s.event("D_0"), s.pos("D_0")) == (Event.MOVE, (2, 1))
    assert s.infos["H_0"]["action_mask"].tolist() == [1, 1, 0, 1, 1]
    s = run.step(D_0=RIGHT, H_0=DOWN)  # H walks; the debris is an obstacle for it
    assert s.pos("H_0") == (2, 0)
    assert s.infos["H_0"]["action_mask"].tolist() == [1, 0, 0, 0, 1]
    s = run.step(D_0=STAY, H_0=RIGHT)
    assert (s.event("H_0"), s.pos("H_0")) == (Event.BUMP, (2, 0))
    state = run.env.state()
    assert state[0].tolist() == [[0, 1, 1, 0, 0], [0, 0, 0, 0, 0], [0, 1, 0, 0, 0]]  # walls, rubble, debris


def test_a_drone_without_the_terrain_bumps_into_it() -> None:
    scn = Scenario.from_ascii(
        """
        D~.B
        ....
        G..@
        """,
        terrain=WATER,
        agent_types={**BOAT, "D": AgentType(passes=("#",))},
        shaping=0.0,
    )
    env = rescue_v0.parallel_env(scn, obs_mode="position")
    _, infos = env.reset(seed=0)
    assert infos["D_0"]["action_mask"].tolist() == [0, 1, 0, 0]
    assert infos["B_0"]["action_mask"].tolist() == [0, 1, 1, 0]
    assert infos["G_0"]["action_mask"].tolist() == [1, 0, 0, 1]
    # The batched engine: the same masks.
    _, vec_infos = RescueVectorEnv(scn, 2, obs_mode="position", seed=0).reset()
    assert vec_infos["action_mask"][1].tolist() == [[0, 1, 0, 0], [0, 1, 1, 0], [1, 0, 0, 1]]


# ---------------------------------------------------------------------- discovery


def hidden(text: str, **fields: Any) -> Runner:
    fields.setdefault("hidden_targets", True)
    fields.setdefault("rewards", {"discover": 3.0})
    fields.setdefault("agent_types", {"H": AgentType(sense_radius=1), "M": AgentType(sense_radius=1)})
    return Runner(text, **fields)


def test_discovery_after_a_move_pays_and_shows_the_target() -> None:
    run = hidden(
        """
        H....h.
        .......
        M.....@
        """,
        obs_mode="position_targets",
    )
    assert {a: i["discovered"] for a, i in run.infos.items()} == {"H_0": 0, "M_0": 0}
    assert run.obs["H_0"] == 0  # no bit: the target is not discovered
    assert run.env.state()[-1].sum() == 0  # the discovered channel
    assert run.present_targets() == [(0, 5, "h")]  # state() shows every present target
    for m_move in (UP, DOWN, UP):
        s = run.step(H_0=RIGHT, M_0=m_move)
        assert s.infos["H_0"]["discovered"] == 0
        assert s.rewards == {"H_0": -1.0, "M_0": -1.0}
    assert run.obs["H_0"] == 3
    s = run.step(H_0=RIGHT, M_0=DOWN)  # H at (0, 4): the target one cell away
    assert s.infos["H_0"]["discovered"] == 1
    assert s.infos["M_0"]["discovered"] == 0
    assert s.rewards == {"H_0": -1.0 + 3.0, "M_0": -1.0}
    assert s.obs["H_0"] == 4 + 21 * 1
    assert s.obs["M_0"] == 14 + 21 * 1  # shared by the team
    assert run.env.state()[-1].tolist()[0] == [0, 0, 0, 0, 0, 1, 0]
    s = run.step(H_0=LEFT, M_0=UP)  # never undone, paid once
    assert s.infos["H_0"]["discovered"] == 0
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0}
    assert s.obs["H_0"] == 3 + 21


def test_discovery_at_reset_counts_but_pays_nothing() -> None:
    run = hidden(
        """
        H.h..m.
        .......
        ...M..@
        """,
        obs_mode="grid",
        agent_types={"H": AgentType(sense_radius=2), "M": AgentType(sense_radius=None)},
    )
    assert {a: i["discovered"] for a, i in run.infos.items()} == {"H_0": 1, "M_0": 2}
    channels = 1 + 1 + 1 + 2 + 2 + 1  # obstacles, exit, self, H, M, h, m, visited
    assert run.obs["H_0"].shape == (channels, 3, 7)
    assert run.obs["H_0"][5, 0, 2] == 1.0  # h
    assert run.obs["H_0"][6, 0, 5] == 1.0  # m
    assert run.env.state().shape == (2 + 2 + 2 + 1, 3, 7)
    s = run.step(H_0=DOWN, M_0=UP)
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0}
    assert {a: i["discovered"] for a, i in s.infos.items()} == {"H_0": 0, "M_0": 0}


def test_several_agents_seeing_one_target_in_one_step_are_each_paid() -> None:
    run = hidden(
        """
        H.h.M
        .....
        ....@
        """,
        obs_mode="grid",
    )
    assert run.obs["H_0"][5].sum() == 0.0  # channels: obstacles, exit, self, H, M, h, visited
    s = run.step(H_0=RIGHT, M_0=LEFT)
    assert {a: i["discovered"] for a, i in s.infos.items()} == {"H_0": 1, "M_0": 1}
    assert s.rewards == {"H_0": 2.0, "M_0": 2.0}
    assert s.obs["H_0"][5].tolist() == [[0, 0, 1, 0, 0], [0] * 5, [0] * 5]
    assert s.obs["M_0"][5].tolist() == s.obs["H_0"][5].tolist()


def test_discovery_is_added_before_the_team_sum() -> None:
    run = hidden(
        """
        H.h.M
        .....
        ....@
        """,
        reward_mode="team",
    )
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert {a: i["discovered"] for a, i in s.infos.items()} == {"H_0": 1, "M_0": 0}
    assert s.rewards == {"H_0": 1.0, "M_0": 1.0}  # (-1 + 3) + (-1)


def test_a_spawned_target_is_discovered_in_the_step_it_appears() -> None:
    run = hidden(
        """
        H......
        .......
        M.....@
        """,
        target_kinds={"h": TargetKind(("H",))},
        events=({"kind": "spawn", "at": 1, "target": "h", "cell": [1, 1]},),
        allow_stay=True,
        obs_mode="position_targets",
    )
    s = run.step(H_0=STAY, M_0=STAY)
    assert {a: i["discovered"] for a, i in s.infos.items()} == {"H_0": 1, "M_0": 1}
    assert s.rewards == {"H_0": 2.0, "M_0": 2.0}
    assert s.obs["H_0"] == 0 + 21


def test_a_joiner_sees_in_its_join_step_but_is_paid_0() -> None:
    run = hidden(
        """
        H...h..
        M......
        ......@
        """,
        events=({"kind": "join", "at": 1, "agent_type": "M", "cell": [0, 5]},),
        obs_mode="grid",
    )
    s = run.step(H_0=DOWN, M_0=RIGHT)
    assert s.event("M_1") is Event.JOIN
    assert s.infos["M_1"]["discovered"] == 1
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0, "M_1": 0.0}
    h_channel = 2 + 1 + 2  # obstacles, exit, self, H, M, then h
    assert s.obs["H_0"][h_channel, 0, 4] == 1.0  # shared by the team
    s = run.step(H_0=DOWN, M_0=RIGHT, M_1=DOWN)
    assert s.infos["M_1"]["discovered"] == 0
    assert s.obs["H_0"][h_channel, 0, 4] == 1.0  # never undone


def test_a_visit_to_an_undiscovered_target_counts() -> None:
    run = hidden(
        """
        Hh..
        M..@
        """,
        agent_types={"H": AgentType(sense_radius=0), "M": AgentType(sense_radius=0)},
        obs_mode="grid",
    )
    assert run.infos["H_0"]["discovered"] == 0
    assert run.obs["H_0"][5].sum() == 0.0  # the h channel does not show it
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"H_0": 10.0, "M_0": -1.0}
    assert s.infos["H_0"]["discovered"] == 0  # removed before the end of the step: never seen


def test_the_visited_channel_shows_discovered_targets_only() -> None:
    run = hidden(
        """
        M.x..
        H...@
        """,
        agent_types={"H": AgentType(sense_radius=0), "M": AgentType(sense_radius=0)},
        obs_mode="grid",
    )
    run.step(H_0=RIGHT, M_0=DOWN)
    s = run.step(H_0=RIGHT, M_0=UP)
    assert s.infos["H_0"]["discovered"] == 0
    assert s.obs["H_0"][-1].sum() == 0.0
    s = run.step(H_0=UP, M_0=DOWN)  # H's counted visit: it stands on x, so x is discovered
    assert s.event("H_0") is Event.VISIT
    assert s.infos["H_0"]["discovered"] == 1
    assert s.obs["H_0"][-1, 0, 2] == 1.0  # visited
    assert s.obs["M_0"][-1].sum() == 0.0


# ---------------------------------------------------------------------- needs per type


def test_needs_per_type_a_second_agent_of_a_met_type_is_a_move() -> None:
    # The README's example: one H and one M, not two Hs.
    run = Runner(
        """
        H.x.
        H...
        M..@
        """,
        target_kinds={"x": TargetKind(needs={"H": 1, "M": 1})},
        allow_stay=True,
    )
    assert run.scenario.target_kinds["x"].clear_by == ("H", "M")
    run.step(H_0=RIGHT, H_1=STAY, M_0=STAY)
    s = run.step(H_0=RIGHT, H_1=UP, M_0=STAY)
    assert s.event("H_0") is Event.VISIT
    assert s.rewards["H_0"] == -1.0
    run.step(H_0=DOWN, H_1=RIGHT, M_0=UP)
    s = run.step(H_0=DOWN, H_1=RIGHT, M_0=RIGHT)
    assert s.pos("H_1") == (0, 2)
    assert s.event("H_1") is Event.MOVE  # H's count is met
    assert s.rewards["H_1"] == -1.0
    run.step(H_0=STAY, H_1=RIGHT, M_0=RIGHT)  # M at (1, 2)
    s = run.step(H_0=STAY, H_1=STAY, M_0=UP)
    assert s.event("M_0") is Event.CLEAR
    assert s.rewards == {"H_0": -1.0 + 10.0, "H_1": -1.0, "M_0": 10.0}  # H_1 made no counted visit


def test_needs_per_type_with_a_repeated_type_and_the_same_agent_twice() -> None:
    run = Runner(
        """
        HHHx.
        ...M@
        """,
        target_kinds={"x": TargetKind(needs={"H": 2, "M": 1})},
        allow_stay=True,
        joint_payout="visit",
    )
    assert run.env.possible_agents == ["H_0", "H_1", "H_2", "M_0"]
    s = run.step(H_0=STAY, H_1=STAY, H_2=RIGHT, M_0=STAY)
    assert (s.event("H_2"), s.rewards["H_2"]) == (Event.VISIT, 10.0)  # "visit" pays at once
    run.step(H_0=STAY, H_1=STAY, H_2=LEFT, M_0=STAY)
    s = run.step(H_0=STAY, H_1=STAY, H_2=RIGHT, M_0=STAY)  # the same agent again
    assert (s.event("H_2"), s.rewards["H_2"]) == (Event.MOVE, -1.0)
    run.step(H_0=STAY, H_1=STAY, H_2=RIGHT, M_0=STAY)
    s = run.step(H_0=STAY, H_1=RIGHT, H_2=DOWN, M_0=STAY)
    assert s.event("H_2") is Event.EXIT
    s = run.step(H_0=STAY, H_1=RIGHT, M_0=STAY)  # a second, distinct H
    assert (s.event("H_1"), s.rewards["H_1"]) == (Event.VISIT, 10.0)
    run.step(H_0=RIGHT, H_1=RIGHT, M_0=STAY)
    run.step(H_0=RIGHT, H_1=DOWN, M_0=STAY)
    s = run.step(H_0=RIGHT, M_0=STAY)  # a third H: the count of H is met
    assert (s.pos("H_0"), s.event("H_0"), s.rewards["H_0"]) == ((0, 3), Event.MOVE, -1.0)
    assert run.present_targets() == [(0, 3, "x")]
    s = run.step(H_0=RIGHT, M_0=UP)
    assert (s.event("M_0"), s.rewards["M_0"]) == (Event.CLEAR, 10.0)
    assert run.present_targets() == []


def test_needs_per_type_partial_help_of_a_third_type_and_the_clear_payout() -> None:
    run = Runner(
        """
        R.x..
        H...M
        ....@
        """,
        target_kinds={"x": TargetKind(needs={"H": 1, "M": 1})},
        allow_stay=True,
    )
    assert run.scenario.rewards.find["R"]["x"] == 5.0
    run.step(R_0=RIGHT, H_0=STAY, M_0=STAY)
    s = run.step(R_0=RIGHT, H_0=STAY, M_0=STAY)
    assert (s.event("R_0"), s.rewards["R_0"]) == (Event.PARTIAL, 5.0)
    run.step(R_0=RIGHT, H_0=RIGHT, M_0=LEFT)
    run.step(R_0=RIGHT, H_0=RIGHT, M_0=UP)
    s = run.step(R_0=STAY, H_0=UP, M_0=STAY)
    assert (s.event("H_0"), s.rewards["H_0"]) == (Event.VISIT, -1.0)  # "clear" pays at the removal
    s = run.step(R_0=STAY, H_0=DOWN, M_0=LEFT)
    assert (s.event("M_0"), s.event("H_0")) == (Event.CLEAR, Event.MOVE)
    assert s.rewards == {"R_0": -1.0, "H_0": -1.0 + 10.0, "M_0": 10.0}


def test_needs_per_type_within_a_window() -> None:
    run = Runner(
        """
        H.x..M
        ......
        .....@
        """,
        target_kinds={"x": TargetKind(needs={"H": 1, "M": 1}, within=2)},
        allow_stay=True,
    )
    run.step(H_0=RIGHT, M_0=LEFT)
    s = run.step(H_0=RIGHT, M_0=LEFT)  # step 2: H's counted visit opens the window (steps 2..4)
    assert s.event("H_0") is Event.VISIT
    run.step(H_0=DOWN, M_0=STAY)
    run.step(H_0=STAY, M_0=STAY)  # step 4: the window ends unused
    s = run.step(H_0=STAY, M_0=LEFT)  # step 5: M's visit is a first visit again
    assert s.event("M_0") is Event.VISIT
    s = run.step(H_0=UP, M_0=RIGHT)  # H within M's window: removed
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"H_0": 10.0, "M_0": -1.0 + 10.0}


# ---------------------------------------------------------------------- reachability per type


def reach(
    scn: Scenario, obstacles: np.ndarray, start: tuple[int, int], agent_type: str
) -> set[tuple[int, int]]:
    """The cells an agent of ``agent_type`` walks to from ``start``, through free cells, the
    terrain it passes and (with ``"#"``) obstacles; paths do not pass the exit."""
    rows, cols = obstacles.shape
    passes = scn.passes(agent_type)
    terrain = {
        (r, c): ch for r, row in enumerate(scn.layout) for c, ch in enumerate(row) if ch in scn.terrain
    }

    def ok(cell: tuple[int, int]) -> bool:
        if cell in terrain and terrain[cell] not in passes:
            return False
        return "#" in passes or not obstacles[cell]

    exit_cell = scn.parsed.exit
    seen, queue = {start}, deque([start])
    while queue:
        r, c = queue.popleft()
        if (r, c) == exit_cell:
            continue
        for nxt in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nxt[0] < rows and 0 <= nxt[1] < cols and nxt not in seen and ok(nxt):
                seen.add(nxt)
                queue.append(nxt)
    return seen


ISLAND = """
G..~...
...~.#.
B..~.#@
"""  # the cells right of the water are the boat's alone; (0, 6) and (1, 6) too


def test_construction_checks_reachability_per_type() -> None:
    corner = "G...~{}.\n....~~.\nB.....@"  # (0, 5) to (1, 6): only across the water or the exit
    with pytest.raises(ValueError, match=r"row 0, column 5: target 'g' cannot be reached by enough"):
        Scenario.from_ascii(corner.format("g"), terrain=WATER, agent_types=BOAT)
    with pytest.raises(ValueError, match=r"row 0, column 5: target 'x' cannot be reached by enough"):
        Scenario.from_ascii(
            corner.format("x"),
            terrain=WATER,
            agent_types=BOAT,
            target_kinds={"x": TargetKind(needs={"B": 1, "G": 1})},
        )
    assert Scenario.from_ascii(corner.format("b"), terrain=WATER, agent_types=BOAT).parsed.targets == (
        (0, 5),
    )
    with pytest.raises(
        ValueError, match="the exit at row 2, column 6 is unreachable for every agent of type 'G'"
    ):
        Scenario.from_ascii(ISLAND, terrain=WATER, agent_types=BOAT)


ISLE = """
G..~~~.
...~.~.
...~~~.
B.....@
"""  # (1, 4) is an island that only the boat reaches


def test_random_targets_go_where_their_clearers_reach() -> None:
    on_island = 0
    for seed in range(30):
        scn = Scenario.from_ascii(
            ISLE,
            terrain=WATER,
            agent_types=BOAT,
            target_kinds={"g": TargetKind(("G",)), "b": TargetKind(("B",))},
            random_targets={"g": 2, "b": 3},
            layout_seed=seed,
        )
        p = scn.parsed
        g_reach = reach(scn, p.obstacles, (0, 0), "G")
        for (r, c), kind in zip(p.targets, p.target_kinds, strict=True):
            assert scn.layout[r][c] != "~"  # plain cells only
            if kind == "g":
                assert (r, c) in g_reach
            on_island += (r, c) == (1, 4)
    assert on_island > 0  # the boat's victims do land on the island


def test_layout_draws_keep_every_type_on_its_way() -> None:
    text = """
    G......
    .......
    .~~~~~.
    B.....@
    """
    scn = Scenario.from_ascii(
        text,
        terrain=WATER,
        agent_types=BOAT,
        target_kinds={"g": TargetKind(("G",))},
        random_targets={"g": 2},
        random_obstacles=0.35,
        layout_mode="per_episode",
    )
    for i in range(20):
        p = scn.layout_at(i)
        g_reach = reach(scn, p.obstacles, (0, 0), "G")
        assert p.exit in g_reach
        assert all(cell in g_reach for cell in p.targets)
        assert p.exit in reach(scn, p.obstacles, (3, 0), "B")
        assert not any(
            p.obstacles[r, c] for r, row in enumerate(scn.layout) for c, ch in enumerate(row) if ch == "~"
        )


def test_random_spawns_go_only_where_enough_clearing_agents_reach() -> None:
    scn = Scenario.from_ascii(
        ISLE,
        terrain=WATER,
        agent_types=BOAT,
        target_kinds={"g": TargetKind(("G",)), "b": TargetKind(("B",))},
        events=(
            {"kind": "spawn", "rate": 1.0, "count": 3, "target": "g"},
            {"kind": "spawn", "rate": 1.0, "count": 3, "target": "b"},
        ),
        allow_stay=True,
        max_cycles=5,
    )
    env = rescue_v0.parallel_env(scn, obs_mode="position")
    b_on_island = 0
    for seed in range(15):
        env.reset(seed=seed)
        for _ in range(3):
            env.step({"G_0": STAY, "B_0": STAY})
        state = env.state()
        b_channel = 1 + 1 + 1 + 2  # obstacles, water, exit, G, B, then b and g
        assert state[b_channel].sum() + state[b_channel + 1].sum() == 6
        assert state[b_channel + 1, 1, 4] == 0.0  # no g on the island
        b_on_island += int(state[b_channel, 1, 4])
    assert b_on_island > 0


def test_random_debris_never_cuts_a_walker_off_the_cells_it_reaches_on_its_own_type() -> None:
    # G's only way to the exit runs below the water; the boat's crosses it. Debris that cut
    # G's way would be allowed by a check that let G walk on water.
    scn = Scenario.from_ascii(
        """
        G..~.@
        ##.~.#
        B.....
        """,
        terrain=WATER,
        agent_types=BOAT,
        events=({"kind": "debris", "rate": 1.0, "count": 1},),
        allow_stay=True,
        max_cycles=3,
    )
    env = rescue_v0.parallel_env(scn, obs_mode="position")
    fallen = set()
    for seed in range(40):
        env.reset(seed=seed)
        env.step({"G_0": STAY, "B_0": STAY})
        obstacles = env.state()[0].astype(bool)
        assert scn.parsed.exit in reach(scn, obstacles, (0, 0), "G")
        assert scn.parsed.exit in reach(scn, obstacles, (2, 0), "B")
        fallen.update(map(tuple, np.argwhere(obstacles & ~scn.parsed.obstacles)))
    assert fallen == {(2, 5)}  # the one plain cell whose loss cuts nobody off


# ---------------------------------------------------------------------- bad input


@pytest.mark.parametrize("ch", ["a", "Z", "5", ".", "#", "@", " ", "~~"])
def test_a_terrain_character_must_be_punctuation(ch: str) -> None:
    with pytest.raises(ValueError, match=r"terrain: .* cannot be a terrain character"):
        Scenario.from_ascii("H..\n..@", terrain={ch: "water"})


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"agent_types": {"Z": AgentType()}}, "agent_types: unknown agent type 'Z'"),
        (
            {"agent_types": {"B": AgentType(passes=("^",))}},
            r"agent_types.B.passes: '\^' is neither '#' nor a terrain",
        ),
        ({"agent_types": {"B": {"sense_radius": -1}}}, "agent_types.B: sense_radius must be a non-negative"),
        ({"agent_types": {"B": {"speed": 2}}}, "agent_types.B.speed: unknown key"),
        (
            {"events": ({"kind": "debris", "at": 1, "cell": [0, 1]},)},
            r"events\[0\].cell: \[0, 1\] is terrain '~'",
        ),
        (
            {"events": ({"kind": "join", "at": 1, "agent_type": "B", "cell": [1, 1]},)},
            r"events\[0\].cell: .* terrain",
        ),
        ({"target_kinds": {"x": TargetKind(needs={"H": 1, "Q": 1})}}, "needs names agent type 'Q'"),
        (
            {"target_kinds": {"x": TargetKind(needs={"H": 2})}},
            r"needs.H=2 but the map and its joiners have only 1",
        ),
    ],
)
def test_bad_capability_fields_are_value_errors_naming_the_field(
    fields: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_ascii(
            "H~.x\nB~..\n...@", terrain=WATER, agent_types=fields.pop("agent_types", BOAT), **fields
        )


def test_agent_type_and_needs_validate_themselves() -> None:
    with pytest.raises(ValueError, match="sense_radius must be a non-negative integer"):
        AgentType(sense_radius=-1)
    with pytest.raises(ValueError, match="passes must be a list"):
        AgentType(passes="~")
    with pytest.raises(ValueError, match="cannot be combined with order"):
        TargetKind(("H", "M"), needs={"H": 1, "M": 1}, order=("H", "M"))
    with pytest.raises(ValueError, match=r"clear_by \('H',\) must be the types of needs \['H', 'M'\]"):
        TargetKind(("H",), needs={"H": 1, "M": 1})
    with pytest.raises(ValueError, match=r"needs\.M: must be a positive integer"):
        TargetKind(needs={"H": 1, "M": 0})
    kind = TargetKind(needs={"M": 1, "H": 2})
    assert list(kind.needs) == ["H", "M"]
    assert kind.total_needs == 3
    assert kind == TargetKind(("M", "H"), {"H": 2, "M": 1})
    assert hash(kind) == hash(TargetKind(("M", "H"), {"H": 2, "M": 1}))
    with pytest.raises(TypeError):
        kind.needs["H"] = 5  # type: ignore[index]


# ---------------------------------------------------------------------- fronts


def test_terrain_channels_follow_the_obstacles_channel_in_sorted_order() -> None:
    scn = Scenario.from_ascii(
        """
        H^~.
        .~^.
        M..@
        """,
        terrain={"~": "water", "^": "rubble field"},
        agent_types={"H": AgentType(passes=("~", "^")), "M": AgentType(passes=("^",))},
    )
    env = rescue_v0.parallel_env(scn, obs_mode="grid")
    obs, infos = env.reset(seed=0)
    assert obs["H_0"].shape == (1 + 2 + 1 + 1 + 2 + 0 + 1, 3, 4)
    assert obs["H_0"][1].tolist() == [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0]]  # "^" sorts first
    assert obs["H_0"][2].tolist() == [[0, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 0]]  # then "~"
    assert obs["H_0"][3].tolist() == [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]]  # the exit
    assert obs["H_0"][0].sum() == 0.0  # terrain is not an obstacle
    assert env.state().shape == (1 + 2 + 1 + 2, 3, 4)
    assert env.state()[1].tolist() == obs["H_0"][1].tolist()
    assert infos["M_0"]["action_mask"].tolist() == [1, 0, 0, 1]
    plain = rescue_v0.parallel_env(scn.replace(terrain={}, agent_types={}, layout=("H...", "....", "M..@")))
    assert plain.observation_space("H_0").shape == (6 * 12,)
    assert plain.state_space.shape == (4, 3, 4)


def test_toml_round_trip_and_flood_map() -> None:
    scn = Scenario.from_toml(MAPS_DIR / "flood.toml")
    assert Scenario.from_toml(scn.to_toml()) == scn
    assert hash(Scenario.from_toml(scn.to_toml())) == hash(scn)
    assert scn.terrain == {"~": "water"}
    assert scn.agent_types["D"] == AgentType(passes=("#", "~"), sense_radius=4)
    assert dict(scn.target_kinds["x"].needs) == {"B": 1, "G": 1}
    assert scn.hidden_targets
    assert scn.reward_mode == "team"
    plain = Scenario.from_ascii("H.h\n..@")
    text = plain.to_toml()
    for key in ("terrain", "agents", "hidden_targets", "discover"):
        assert key not in text  # a scenario without them writes the TOML it always did


def test_renders_draw_terrain_and_mark_undiscovered_targets() -> None:
    from hadq_env import render

    env = rescue_v0.parallel_env(MAPS_DIR / "flood.toml", render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert text.splitlines()[0] == "G..#..~~..?."  # the drone (radius 4) has not seen b yet
    assert text.splitlines()[2] == ".g....~~.##."
    rgb = rescue_v0.parallel_env(MAPS_DIR / "flood.toml", render_mode="rgb_array")
    rgb.reset(seed=0)
    frame = rgb.render()
    water = frame[0 * 40 + 20, 6 * 40 + 20]
    assert tuple(water) == render.TERRAIN_MEANINGS["~"][1] == (150, 200, 255)
    faint = frame[0 * 40 + 30, 10 * 40 + 20]  # inside b's triangle: faint over white
    world = rgb.unwrapped.world
    colour = np.array(render.kind_colour(world, world.kinds.index("b")), np.float32)
    expected = np.rint(render.UNDISCOVERED * colour + (1 - render.UNDISCOVERED) * 255.0)
    assert faint.tolist() == expected.astype(np.uint8).tolist()


def test_the_aec_env_runs_on_flood() -> None:
    from pettingzoo.test import api_test

    api_test(rescue_v0.env(scenario=MAPS_DIR / "flood.toml"), num_cycles=30)
