"""Hypothesis strategies of random scenarios for the vector env's tests: static batches
(``scenario_batches``), the dynamic world on top of them (``dynamic_scenarios``) and agent
types with capabilities (``capability_scenarios``); and the egocentric view's radius
(``view_radii``)."""

from __future__ import annotations

from typing import Any

from hypothesis import assume
from hypothesis import strategies as st

from hadq_env import Scenario, TargetKind

TYPES = "HMQ"
KINDS = "hmqxy"


def view_radii() -> st.SearchStrategy[int | None]:
    """``view_radius`` of the ``flat`` and ``grid`` modes: ``None`` (the whole grid) or a
    window from the agent's own cell (0) to one wider than every map drawn here (7: the
    window runs off the grid on every side)."""
    return st.one_of(st.none(), st.integers(0, 7))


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


EVENT_KINDS = ("spawn", "debris", "open", "join", "leave")


@st.composite
def dynamic_scenarios(draw: st.DrawFn) -> Scenario:
    base = draw(scenario_batches())[0][0]
    rows, cols = base.parsed.rows, base.parsed.cols
    types = sorted(set(base.parsed.agent_types))
    events: list[dict[str, Any]] = []
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(EVENT_KINDS if base.kinds else EVENT_KINDS[1:]))
        ev: dict[str, Any] = {"kind": kind}
        if draw(st.booleans()):
            ev["at"] = draw(st.integers(0, base.max_cycles))
        else:
            ev["rate"] = draw(st.sampled_from([0.25, 0.5, 1.0]))
            ev["count"] = draw(st.integers(1, 3))
            if draw(st.booleans()):
                ev["until"] = draw(st.integers(1, base.max_cycles))
        if kind in ("spawn", "debris", "open", "join") and draw(st.booleans()):
            ev["cell"] = [draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))]
        if kind == "spawn":
            ev["target"] = draw(st.sampled_from(sorted(base.kinds)))
        elif kind == "join":
            ev["agent_type"] = draw(st.sampled_from(types))
        elif kind == "leave":
            ev["agent"] = draw(st.sampled_from([*base.agent_ids, *types]))
        events.append(ev)
    fields: dict[str, Any] = {"events": tuple(events)}
    if draw(st.booleans()):
        fields["layout_mode"] = "per_episode"
        fields["num_layouts"] = draw(st.sampled_from([None, 1, 3]))
        fields["random_obstacles"] = draw(st.sampled_from([0.0, 0.1, 0.25]))
        fields["random_targets"] = {k: draw(st.integers(0, 2)) for k in base.random_targets}
    special = {}  # some kinds made ordered, timed or rubble
    for k, spec in base.target_kinds.items():
        if draw(st.booleans()):
            order: tuple[str, ...] = ()
            if draw(st.booleans()):
                pick = st.sampled_from(spec.clear_by)
                order = tuple(draw(st.lists(pick, min_size=spec.needs, max_size=spec.needs)))
            within = draw(st.sampled_from([None, 1, 3]))
            blocking = draw(st.booleans())
            if order or within is not None or blocking:
                special[k] = TargetKind(
                    spec.clear_by, spec.needs, order=order, within=within, blocking=blocking
                )
    if special:
        fields["target_kinds"] = {**base.target_kinds, **special}
    assume(events or "layout_mode" in fields or special)  # static worlds take the vectorised path
    try:
        scn = base.replace(**fields)
        scn.parsed  # noqa: B018 - builds (and checks) the representative layout
    except ValueError:
        assume(False)  # e.g. a join on a wall, more random targets than cells
    return scn


CAPABLE = """
G..~~.b
.D.~~..
..x..B@
"""


@st.composite
def capability_scenarios(draw: st.DrawFn) -> Scenario:
    """The map above with water only the boat (and sometimes the drone) passes, a drone over
    walls, hidden targets, needs per type (two ground rescuers when one joins), and sometimes
    events, per-episode layouts, team rewards and rubble."""
    drone_passes = draw(st.sampled_from([("#",), ("#", "~"), ()]))
    events: list[dict[str, Any]] = []
    join = draw(st.booleans())
    if join:  # a second ground rescuer, so that a kind may need two
        events.append({"kind": "join", "at": draw(st.integers(0, 3)), "agent_type": "G", "cell": [0, 1]})
    needs = [{"B": 1, "G": 1}, 2, {"G": 1}, *([{"B": 1, "G": 2}] if join else [])]
    x_needs: Any = draw(st.sampled_from(needs))
    if draw(st.booleans()):
        events.append({"kind": "spawn", "rate": 0.5, "count": 2, "target": draw(st.sampled_from("gx"))})
    if draw(st.booleans()):
        events.append({"kind": "debris", "rate": 0.5, "count": 2})
    if draw(st.booleans()):
        events.append({"kind": "open", "rate": 0.5, "count": 1})
    if draw(st.booleans()):
        events.append({"kind": "leave", "at": draw(st.integers(1, 6)), "agent": draw(st.sampled_from("BDG"))})
    layouts: dict[str, Any] = {}
    if draw(st.booleans()):  # per-episode layouts: random walls and targets on plain cells
        layouts = {
            "layout_mode": "per_episode",
            "num_layouts": draw(st.sampled_from([None, 3])),
            "random_obstacles": draw(st.sampled_from([0.1, 0.2])),
            "random_targets": {"g": draw(st.integers(0, 1))},
        }
    scn = Scenario.from_ascii(
        CAPABLE,
        **layouts,
        terrain={"~": "water"},
        agent_types={
            "B": {"passes": ["~"], "sense_radius": draw(st.sampled_from([0, 1, None]))},
            "D": {"passes": list(drone_passes), "sense_radius": draw(st.sampled_from([2, None]))},
            "G": {"sense_radius": draw(st.sampled_from([0, 1]))},
        },
        target_kinds={
            "b": TargetKind(("B",), blocking=draw(st.booleans())),
            "g": TargetKind(("G",)),
            "x": TargetKind(("B", "G"), x_needs) if isinstance(x_needs, int) else TargetKind(needs=x_needs),
        },
        hidden_targets=draw(st.booleans()),
        rewards={"discover": draw(st.sampled_from([0.0, 2.5]))},
        reward_mode=draw(st.sampled_from(["individual", "team"])),
        joint_payout=draw(st.sampled_from(["clear", "visit"])),
        allow_stay=draw(st.booleans()),
        events=tuple(events),
        max_cycles=draw(st.integers(5, 20)),
    )
    return scn
