r"""
# Rescue

A post-disaster rescue grid in which heterogeneous agents search for targets and leave
through an exit: the environment of *Heterogeneous Agent Cooperative Planning Based on
Q-Learning* (Gan, Liu, Wang, Ye; IJCTE 13(1), 2021), called HADQ there.

How to use it: make the env with a scenario (a preset, a shipped map such as
`"aftershock"`, a `.toml` file or a `Scenario`), reset it with a seed, and step it with one
action per agent on the grid until `env.agents` is empty. Random legal moves on the paper's
map (each agent's `info["action_mask"]` marks the moves that do not bump):

```python
from hadq_env import rescue_v0

env = rescue_v0.parallel_env("experiment2", render_mode="ansi")
observations, infos = env.reset(seed=0)
while env.agents:
    actions = {a: env.action_space(a).sample(infos[a]["action_mask"]) for a in env.agents}
    observations, rewards, terminations, truncations, infos = env.step(actions)
print(env.render())  # the text map at the end: who is where, what is left
```

`python -m hadq_env.play aftershock` plays a map with the keyboard (Manual Control below);
the tables below say what the observations, actions, rewards and arguments are.

This card is the docstring of the module `hadq_env.rescue_v0`, so `help(rescue_v0)` shows it;
`docs/rescue.md` is the same text, and the tests check both against the code.

| Import             | `from hadq_env import rescue_v0`                         |
|--------------------|----------------------------------------------------------|
| Actions            | Discrete                                                 |
| Parallel API       | Yes                                                      |
| Manual Control     | Yes                                                      |
| Agents             | `agents= ['H_0', 'M_0']`                                 |
| Agents             | 2                                                        |
| Action Shape       | ()                                                       |
| Action Values      | Discrete(4) (Discrete(5) with `allow_stay=True`)         |
| Observation Shape  | (900,)                                                   |
| Observation Values | [0, 1]                                                   |
| State Shape        | (7, 10, 10)                                              |
| State Values       | [0, 1]                                                   |

The shapes are those of the default scenario (`"experiment2"`, the paper's 10 x 10 map with
agent types `H` and `M` and target kinds `h`, `m`, `x`) in the default `obs_mode="flat"`;
other scenarios and modes have the shapes given under Observation Space. An action is one
integer (a `Discrete` space, whose shape is `()`), not a length-1 array.

## Description

The world is a grid of `rows x cols` cells, row 0 at the top. A cell is free or an obstacle,
and everything outside the grid counts as an obstacle. There is one exit. Every agent has a
type (an uppercase letter, e.g. `H` and `M` in the paper) and a start cell; every target has
a kind (a lowercase letter) with a rule `TargetKind(clear_by, needs)`: the agent types whose
visits count towards clearing it, and how many distinct such agents must have stepped on it
before it is removed. In the paper's scenarios `h` is cleared by `H`, `m` by `M`, and `x` is
the joint target, removed only when both an `H` and an `M` agent have found it.

A *derived* joint kind (a kind letter that is no agent type on the map, like the paper's `x`)
is `TargetKind(<every type>, needs=2)`: it needs two distinct visitors of its clearing types,
of any types, so two `H` agents remove it too. To ask for one agent of each type, give
`needs` as a mapping from type to count, `TargetKind(needs={"H": 1, "M": 1})` (TOML
`needs = {H = 1, M = 1}`; `clear_by` is then its keys): a visit by a type whose count is
already met does not count. The presets keep `needs=2`, so the reproduction is unchanged.

All agents move at once. One step:

1. *Bump.* An agent whose move leads outside the grid or into an obstacle stays put.
2. *Collision.* Two or more agents moving into the same cell, two agents swapping cells, or
   an agent moving into a cell whose occupant stays put are blocked and stay put, repeated
   until no new agent is blocked. A rotation in which every agent moves on is allowed. Moves
   onto the (open) exit never conflict.
3. Unblocked agents move.
4. *Targets.* An agent that moved onto a present target whose `clear_by` holds its type, and
   that has not visited it before, makes a *counted visit*; when the number of distinct
   counted visitors reaches `needs` the target is removed. An agent of another type gives
   *partial help* and the target stays.
5. *Exit.* An agent that moved onto the exit is terminated and leaves the grid (and, after
   this step, `env.agents`). With `exit_requires_clear=True` the exit is an ordinary free
   cell until every target is removed.
6. *Truncation.* After `max_cycles` steps all remaining agents are truncated.
7. *World events* (off by default): at the end of the step targets may appear, debris fall,
   walls open, agents join or be recalled (see Open world).

Agent ids are `"{type}_{i}"`, `i` counting the agents of that type from 0 in reading order
(row by row, left to right) of their start cells; `possible_agents` lists all agents in that
reading order. `rescue_v0.env()` is the AEC version (PettingZoo's `parallel_to_aec` plus the
order-enforcing wrapper) and takes the same arguments; with pettingzoo >= 1.27,
`pettingzoo.make("parallel", "hadq/rescue-v0", **kwargs)` works too.

Copies and pickles differ, on purpose. `copy.deepcopy(env)` (of the ParallelEnv or the AEC
env, also in mid-episode) keeps the episode: the copy has the same state, step count,
`agents`, `np_random` and space generators, and then steps independently of the original
(the same actions give the same observations and rewards), for look-ahead and tree search.
Pickling follows PettingZoo's convention (gymnasium's `EzPickle`), so that vectorising
libraries can ship the environment to worker processes: an unpickled env is a fresh one
built from the same arguments, to be `reset()` before use.

`reset(seed=s)` seeds the action and observation spaces and sets `env.np_random` to a
`numpy.random.Generator` made by `gymnasium.utils.seeding.np_random(s)`, as PettingZoo's own
environments do (SuperSuit's `frame_skip` reads it); `reset()` without a seed continues that
generator. The rules are deterministic: only per-episode layouts and random world events
draw from it (see Open world).

Scenarios (maps, agent types, target kinds, rewards) are data: see
[docs/scenarios.md](scenarios.md) for the text map legend and the TOML format.

## Example maps

The default scenario is pictured at the top of the README. The example files shipped in
`hadq_env/maps/` (`hadq_env.scenarios.MAPS_DIR`), at reset as `render_mode="rgb_array"`
draws them with `render_legend=True` (`python docs/make_pictures.py` redraws the pictures):

- `aftershock.toml`, the open, dynamic world on 6 x 12: debris falls (brown), new victims
  appear, a wall opens, a third rescuer joins late and one is recalled:

  ![aftershock.toml at reset](figures/map_aftershock.png)

- `collapsed_building.toml`, 7 x 11: rubble `r` that only `M` clears closes a room and a
  pocket whose victims `h` only `H` carries out:

  ![collapsed_building.toml at reset](figures/map_collapsed_building.png)

- `corridor.toml`, a 3 x 7 two-lane corridor with `h`, `m` and a joint `x`:

  ![corridor.toml at reset](figures/map_corridor.png)

- `detour.toml`, 6 x 7, of the ladder: a victim `h` in a dead end off the way to the exit:

  ![detour.toml at reset](figures/map_detour.png)

- `flood.toml`, 8 x 12, agents that differ in what they can do: flooded streets (light blue)
  that only the boat `B` passes, a drone `D` that flies over walls and water, senses victims 4
  cells away and clears nothing, ground rescuers `G` that sense 1 cell around them, hidden
  victims (faint until someone comes near) and a victim `x` that needs one boat and one ground
  rescuer (`needs = {B = 1, G = 1}`), with one team reward:

  ![flood.toml at reset](figures/map_flood.png)

- `joint.toml`, 5 x 7, of the ladder: a victim `x` that needs one `H` and one `M`:

  ![joint.toml at reset](figures/map_joint.png)

- `large_three_types.toml`, 12 x 16 with three agent types `H`, `M`, `D` (yellow, green,
  cyan), their own kinds `h`, `m`, `d` and a joint `x`:

  ![large_three_types.toml at reset](figures/map_large_three_types.png)

- `level_set.toml`, a level set of 200 per-episode layouts (random walls and victims; layout
  0 shown) for train/test splits:

  ![level_set.toml at reset](figures/map_level_set.png)

- `ordered_exit.toml`, 5 x 8, whose exit opens only once every target is removed:

  ![ordered_exit.toml at reset](figures/map_ordered_exit.png)

- `rubble.toml`, 6 x 7, of the ladder: rubble `r` that only `M` clears is the door to a
  victim `h` only `H` carries out:

  ![rubble.toml at reset](figures/map_rubble.png)

- `scout.toml`, 6 x 8, of the ladder: hidden victims that the scout `S` (sense radius 3,
  clears nothing) finds for `H` (sense radius 1):

  ![scout.toml at reset](figures/map_scout.png)

- `stretcher.toml`, 5 x 9: a stretcher `s` needs an `H` and an `M` within 3 steps of each
  other, beside each type's own victims:

  ![stretcher.toml at reset](figures/map_stretcher.png)

## Observation Space

Every agent has the same observation space (the same cached object), and every observation's
dtype is its space's dtype. `R x W` is the grid, `T` the number of agent types (in order of
first appearance on the map, `H`, `M` for the paper), `K` the number of target kinds
(sorted, `h`, `m`, `x` for the paper).

The `"grid"` tensor has `C = 4 + G + T + K` channels, `G` the number of terrain characters
(0 without `terrain`), in this order (9 for the default scenario):

1. obstacles (in egocentric views also the cells outside the grid),
1. one channel per terrain character, in sorted order (none without `terrain`),
2. the exit,
3. this agent (`self`),
4. one channel per agent type: the *other* agents of that type on the grid,
5. one channel per target kind: present targets,
6. present targets this agent has already visited or helped.

With `hidden_targets=True` the target channels, the visited channel and the
`position_targets` bits show only the targets the team has discovered (see Capabilities).

| `obs_mode` | space | default scenario |
|---|---|---|
| `"flat"` (default) | `Box(0, 1, (C*R*W,), float32)`: the `"grid"` tensor flattened | `(900,)` |
| `"grid"` | `Box(0, 1, (C, R, W), float32)` | `(9, 10, 10)` |
| `"grid"`, `view_radius=r` | `Box(0, 1, (C, 2r+1, 2r+1), float32)`, egocentric, outside cells as obstacles | `(9, 5, 5)` with `r=2` |
| `"flat"`, `view_radius=r` | `Box(0, 1, (C*(2r+1)**2,), float32)` | `(225,)` with `r=2` |
| `"position"` | `Discrete(R*W)`: `row*W + col`, the paper's tabular state | `Discrete(100)` |
| `"position_targets"` | `Discrete(R*W*2**N)`, `N` the number of target slots (the map's targets in reading order, then one per possible spawn event): `position + R*W*mask`, bit `j` of `mask` set while target `j` is present; more than 16 slots is a `ValueError` | `Discrete(3200)` (5 targets) |

`view_radius` applies to `"flat"` and `"grid"` only. An agent that has left through the exit
still sees itself on the exit cell in its last observation.

With `mask_in_obs=True` every observation is a dict `{"observation": <the observation of
obs_mode>, "action_mask": <np.int8 array>}` with the matching space
`Dict({"observation": <the space above>, "action_mask": Box(0, 1, (n_actions,), int8)})`, the
convention of PettingZoo's classic environments that Tianshou and others read masks from; the
observation keeps its own dtype.

`state()` returns the global grid as float32 `(C_s, R, W)` with `C_s = 2 + G + T + K`
channels: obstacles, one per terrain character (sorted), the exit, one channel per agent type
(every agent of that type on the grid), one per target kind (every present target, discovered
or not); with `hidden_targets=True` one more, last: the discovered targets. `(7, 10, 10)` for
the default scenario, matching `env.state_space`.

## Action Space

`Discrete(4)`: `0` up, `1` down, `2` left, `3` right (the paper's eq. 1). With
`allow_stay=True`: `Discrete(5)` and `4` stay. An action may be a Python or numpy integer
(or a one-element integer array); anything else, an out-of-range value, an action for a name
that is not in `possible_agents` or a missing action for a live agent is a `ValueError`
naming the agent and the value. Actions for agents of `possible_agents` that are not in
`env.agents` (done, or not yet in the episode) are ignored without being checked (`None`
included), as PettingZoo's own conversions do, because many libraries send an action for
every possible agent in every step. In the AEC env (`rescue_v0.env()`, `raw_env()`) each
agent's action is checked in the `step()` that passes it, although the parallel step runs
at the last agent's turn, and the turn of a done (terminated or truncated) agent takes
`None`, as PettingZoo's AEC API requires: any other action is a `ValueError` saying so,
which leaves the env as it was. A `step()` before the first `reset()` is a
`ValueError`; a `step()` after the episode ended (no agent left) changes nothing and returns
empty dicts.

## Rewards

Per agent and step the base reward is exactly one row of this table, by the agent's own
outcome (defaults are those of `Rewards()` and the paper presets):

| outcome | event | reward | default |
|---|---|---|---|
| bumped (wall, obstacle, boundary) | `BUMP` | `rewards.bump` | -50 |
| blocked by, or run into by, another agent (unless it bumped) | `COLLISION` | `rewards.collision` | -10 |
| reached the exit | `EXIT` | `rewards.exit` | +100 |
| counted visit that removes a `needs=1` target | `CLEAR` | `rewards.find[type][kind]` | 10 (own kind) |
| partial help, first time this agent helps this target | `PARTIAL` | `rewards.find[type][kind]` | 5 (`from_ascii`), 4 (`experiment2`) |
| counted visit to a `needs>=2` target | `VISIT` / `CLEAR` | see `joint_payout` | 10 |
| anything else (move, stay, repeated partial help) | `MOVE` / `STAY` | `rewards.step` | -1 |

The fields of `Rewards(step, bump, collision, exit, find)`:

| Reward | Default | Meaning |
|---|---|---|
| `step` | `-1.0` | every step that earns nothing else |
| `bump` | `-50.0` | moving into a wall, an obstacle or the boundary |
| `collision` | `-10.0` | blocked by, or run into by, another agent |
| `exit` | `100.0` | reaching the exit |
| `find` | `{}` | `find[type][kind]`: clearing, partial help and joint visits; derived from the map when not given (see [docs/scenarios.md](scenarios.md)) |
| `discover` | `0.0` | with `hidden_targets`: added to each agent that sees a target in the step it is discovered (see Capabilities) |

- `joint_payout="clear"` (default): a counted visit to a `needs>=2` target that does not yet
  remove it earns `rewards.step` (event `VISIT`); when the target is removed, every agent
  that made a counted visit to it and is still in the episode receives
  `rewards.find[type][kind]` in that step: the remover as its base reward (event `CLEAR`),
  the others on top of their own base reward. `joint_payout="visit"`: each counted visit
  earns `rewards.find[type][kind]` at once.
- `partial_once=True` (default): partial help is paid once per agent per target; `False`
  pays it on every visit (the literal reading of the paper, which agents can exploit by
  stepping on and off a target).
- *Distance shaping* (the paper's eq. 10), added to every agent's reward each step:
  `+shaping` if its Euclidean distance to the exit decreased, `-shaping` if it increased, 0
  if unchanged. Default `shaping=1.0`; `0` turns it off.
- `reward_mode="team"` gives every agent in the episode the sum of all agents' rewards of
  that step; the default `"individual"` keeps the paper's per-agent rewards.
- Ordered, timed and blocking kinds (`TargetKind(..., order=, within=, blocking=)`, see
  [docs/rules.md](rules.md)): a visit that does not count (out of order, a repeated visit, or
  one of a lost window) is paid as a move (`MOVE`, `rewards.step`); a move into rubble
  (a present blocking target) is a bump (`BUMP`) for a type that cannot clear it, and for one
  that can a visit from where it stands: `VISIT` / `CLEAR` as above when it counts, else
  `STAY` (`rewards.step`).
- World events: an agent that joins gets 0 in that step (`JOIN`); an agent recalled keeps
  that step's reward (`LEAVE`); an inactive agent (`roster="fixed"`) gets 0 (`INACTIVE`) and
  no joint payouts.
- Needs per type (`needs={"H": 1, "M": 1}`): a visit by a type whose count is met is paid as
  a move (`MOVE`, `rewards.step`); for payouts and events the kind counts as `needs = 2`
  (the sum of the counts). A move into terrain the agent's type does not pass is a bump.
- Hidden targets: `rewards.discover` per target an agent sees in the step it is discovered,
  on top of the other rewards and shaping and before the team sum (0 for a joiner in its
  join step, nothing at reset).

## Infos

`infos[agent]` is a dict with fixed keys, present after `reset` and every `step`, all
numeric (so TorchRL can build specs from them):

| key | value |
|---|---|
| `"position"` | `np.int64` array `[row, col]` |
| `"action_mask"` | `np.int8` array of length `n_actions`: 1 for a move that is not a bump; stay is always 1 |
| `"event"` | `hadq_env.Event` (an `IntEnum`): `NONE` after reset, then `MOVE`, `STAY`, `BUMP`, `COLLISION`, `CLEAR`, `PARTIAL`, `VISIT`, `EXIT`, `JOIN` (entered the grid in this step), `LEAVE` (recalled in this step) or `INACTIVE` (not on the grid, `roster="fixed"`) |
| `"active"` | `np.int8`: 1 while the agent is on the grid after this step, 0 once it exited or was recalled and before it joins |
| `"layout"` | `int`: the layout index played (`layout_mode="per_episode"`), `-1` for the fixed layout |
| `"discovered"` | `int`: how many hidden targets this agent discovered in this step (at reset: how many it sees); always 0 without `hidden_targets` |

With `mask_in_obs=True` the mask is in the observation instead (see Observation Space) and
`infos[agent]` has no `"action_mask"` key (TorchRL refuses a mask in both places).

Each step returns fresh dicts, but the two arrays are shared, read-only numpy arrays (one per
cell, made once): copy them (`info["position"].copy()`) before changing them in place.

## Manual Control

`python -m hadq_env.play [SCENARIO]` (a preset name, a shipped map's name or a `.toml` file) opens a pygame window.
With up to four agents each has its own keys, in `possible_agents` order: the arrows, W A S
D, I J K L, the numpad's 8 4 2 6 (stay, with `allow_stay`: Return, E, O, numpad 5); the
agents move together once every agent on the grid has chosen. With `--control one` the
arrows (or W A S D) move one agent (ringed in red on the map), Tab selects the next, and the
others stay put (the session turns `allow_stay` on). The panel below the map shows each agent's last reward,
event, return and observation (`--obs`, default `position`); an agent that has not joined
yet (a `join` world event) reads `inactive: not joined yet`, a recalled one `inactive:
recalled`, and their keys do nothing while they are off the grid. `r` resets, `q` or Esc quits.
`python -m hadq_env.play --help` lists the options.

## Arguments

``` python
rescue_v0.parallel_env(scenario="experiment2", *, obs_mode="flat", view_radius=None,
                       render_mode=None, roster="dynamic", mask_in_obs=False,
                       render_legend=False, **overrides)
rescue_v0.env(...)       # same arguments, AEC version
rescue_v0.raw_env(...)   # same arguments, AEC version without wrappers
```

| Argument | Default | Meaning |
|---|---|---|
| `scenario` | `"experiment2"` | a preset name (`"experiment1"`, `"experiment2"`, `"experiment3"`), a shipped map's name with or without `.toml` (`"aftershock"`, the files of `hadq_env/maps/`, listed by `scenarios.shipped_maps()`), a `Scenario`, or a path to a `.toml` scenario file (which string means what: [docs/scenarios.md](scenarios.md)) |
| `obs_mode` | `"flat"` | `"flat"`, `"grid"`, `"position"` or `"position_targets"` (see Observation Space) |
| `view_radius` | `None` | egocentric view of `2r+1` cells a side for `"flat"` and `"grid"`; `None` sees the whole grid |
| `render_mode` | `None` | `None`, `"human"`, `"rgb_array"` or `"ansi"` |
| `roster` | `"dynamic"` | `"dynamic"`: agents appear in `env.agents` when they join and leave it when they exit or are recalled; `"fixed"`: `env.agents == env.possible_agents` for the whole episode, agents off the grid are inactive (see Open world) |
| `mask_in_obs` | `False` | observations are `{"observation": ..., "action_mask": ...}` dicts and infos have no `"action_mask"` (see Observation Space) |
| `render_legend` | `False` | `"rgb_array"` and `"human"` frames get a legend strip of 64 px below the map (see Rendering) |

Every other keyword names a `Scenario` field and overrides it in the chosen scenario (e.g.
`max_cycles=100`, `shaping=0.0`); an unknown keyword is a `TypeError` naming it (and the
field it is close to: `max_cycle (did you mean max_cycles?)`). The
defaults below are what a `Scenario` built with `Scenario.from_ascii` or from a TOML file
gets when the field is not given; the presets use them too, except `name` and, for
`experiment3`, `random_targets` and `layout_seed`. `required` means the field has no
default; `derived` means it is derived from the map when not given.

| Scenario field | Default | Meaning |
|---|---|---|
| `layout` | required | the text map, one string per row (see [docs/scenarios.md](scenarios.md)) |
| `target_kinds` | derived | kind -> `TargetKind(clear_by, needs)` |
| `rewards` | derived | a `Rewards` (see Rewards); `find` derived from the map |
| `shaping` | `1.0` | distance shaping per step (0 turns it off) |
| `random_targets` | `{}` | kind -> count of targets placed uniformly on free cells, drawn once with `layout_seed` |
| `layout_seed` | `0` | seed of the random target placement (the same for every episode) |
| `max_cycles` | `200` | steps before every remaining agent is truncated |
| `allow_stay` | `False` | adds action `4` (stay) |
| `joint_payout` | `"clear"` | `"clear"` or `"visit"` (see Rewards) |
| `partial_once` | `True` | pay partial help once per agent and target |
| `exit_requires_clear` | `False` | the exit opens only once every target is removed |
| `reward_mode` | `"individual"` | `"individual"` or `"team"` |
| `name` | `"custom"` | the scenario's name (the presets set `"experiment1"`, ...) |
| `layout_mode` | `"fixed"` | `"fixed"`: random obstacles and targets drawn once with `layout_seed`; `"per_episode"`: drawn anew at every reset (see Open world) |
| `num_layouts` | `None` | `"per_episode"`: the level set's size, layouts `start_layout .. start_layout + num_layouts - 1`; `None` unlimited |
| `start_layout` | `0` | `"per_episode"`: the level set's first layout index |
| `random_obstacles` | `0.0` | density in [0, 1) of extra obstacles on free cells (never a start, the exit or a target) |
| `events` | `()` | a tuple of `WorldEvent`: targets that appear, debris, obstacles that open, agents that join or leave (see Open world) |
| `terrain` | `{}` | map character -> terrain name (`{"~": "water"}`); a cell of that character is terrain (see Capabilities) |
| `agent_types` | `{}` | agent type -> `AgentType(passes=(), sense_radius=None)`: the terrain (and `"#"`) it may enter, the radius at which it senses hidden targets |
| `hidden_targets` | `False` | targets are shown only once an agent senses them (see Capabilities) |

```python
from hadq_env import rescue_v0, scenarios

env = rescue_v0.parallel_env("experiment1", obs_mode="position", max_cycles=100, shaping=0.0)
env = rescue_v0.parallel_env(scenarios.experiment3(n_targets=6, layout_seed=3))
env = rescue_v0.parallel_env(scenarios.MAPS_DIR / "large_three_types.toml", render_mode="rgb_array")
```

## Open world

Off by default, so every scenario without these fields behaves as before.
[rules.md](rules.md) states every rule; in short:

- **Per-episode layouts and level sets.** `layout_mode="per_episode"` draws the random
  obstacles (`random_obstacles`, a density in [0, 1)) and the random targets anew at every
  reset. With `num_layouts=n` each reset plays one of the layouts `start_layout ..
  start_layout + n - 1`, drawn from the reset seed; layout `i` is always the same, however
  many resets came before, so `start_layout=0, num_layouts=200` trains and
  `start_layout=10_000` tests on layouts never seen. `reset(options={"layout": i})` plays
  layout `i`; `infos[a]["layout"]` says which one was played.
- **World events.** `Scenario.events` is a tuple of `WorldEvent(kind, at=None, rate=None,
  count=None, until=None, target=None, agent_type=None, agent=None, cell=None)`
  (`from hadq_env import WorldEvent`; TOML `[[events]]` tables, see
  [scenarios.md](scenarios.md)): `"spawn"` a target of kind `target` appears, `"debris"` a
  free cell becomes an obstacle, `"open"` an obstacle becomes free, `"join"` a new agent of
  `agent_type` enters, `"leave"` `agent` (an id, or a type) is recalled. An event fires at
  the end of step `at` (`at=0`: at reset) or, with `rate`, at the end of every step with
  that probability, at most `count` times, up to step `until`; on its fixed `cell` (it waits
  while that cell is not eligible) or on a random eligible cell. Random draws come from a
  stream of their own, seeded by the reset seed: the same seed and actions give the same
  episode.
- **Rosters.** `possible_agents` lists the map's agents, then one id per possible join
  (`H_1` after `H_0`). With `roster="dynamic"` (default) joiners appear in `env.agents` and
  in the dicts of the step in which they join (reward 0, event `JOIN`), agents that exit are
  terminated and agents that are recalled truncated, as PettingZoo requires (PettingZoo's
  `max_cycles_test`, a median over `possible_agents`, does not apply to scenarios with
  joiners). With `roster="fixed"`, `env.agents == env.possible_agents` for the whole
  episode, for libraries that need a constant agent set: an agent not on the grid is
  inactive (observation zeros, reward 0, event `INACTIVE`, one allowed action, its action
  ignored), and at the end every agent that exited is terminated and every other one
  truncated, in the same step.

```python
from hadq_env import Scenario, WorldEvent, rescue_v0

scn = Scenario.from_ascii(
    "H...#.\nM..#m.\n.....@",
    events=[
        WorldEvent("spawn", at=5, target="h", cell=(0, 5)),
        WorldEvent("debris", rate=0.05, count=3),
        WorldEvent("join", at=10, agent_type="H"),
        WorldEvent("leave", at=30, agent="M_0"),
    ],
    target_kinds={"h": {"clear_by": ["H"]}},
)
env = rescue_v0.parallel_env(scn, roster="fixed")
observations, infos = env.reset(seed=0)
assert env.agents == ["H_0", "M_0", "H_1"]
assert infos["H_1"]["event"] == 11 and infos["H_1"]["active"] == 0  # INACTIVE until step 10
```

## Capabilities

Off by default, so every scenario without these fields behaves as before.
[rules.md](rules.md) states every rule; in short:

- **Terrain.** `terrain={"~": "water"}` makes every `~` of the map a terrain cell (any
  printable ASCII punctuation but `.`, `#`, `@`). Terrain is permanent and is an obstacle
  for every type that does not pass it: a move into it is a `BUMP` and its action mask
  says so. Random targets, obstacles, spawns and debris use plain free cells only.
- **Agent types.** `agent_types={"B": AgentType(passes=("~",))}` lets the boat `B` enter
  water; `"#"` in `passes` crosses walls and debris (a drone), never the border and never
  present rubble it cannot clear. `sense_radius=r` is the Chebyshev distance (through walls)
  at which the type senses hidden targets, `None` the whole grid. A type not listed passes
  nothing and senses everything.
- **Hidden targets.** With `hidden_targets=True` a target is *discovered* once an agent on
  the grid is within its type's `sense_radius` of it (at reset, or at the end of a step,
  after moves, targets and world events); discovery is shared by the team and never undone.
  Observations show discovered targets only; `state()` shows every target plus a discovered
  channel; `infos[a]["discovered"]` counts the targets `a` discovered in this step;
  `rewards.discover` pays them. A visit to an undiscovered target counts as usual.
- **Needs per type.** `TargetKind(needs={"B": 1, "G": 1})`: removed once one boat and one
  ground rescuer have made counted visits, in any order (see Description).
- **Reachability.** With terrain or agent types, every target must be reachable, through the
  cells each type passes, by as many distinct agents of its clearing types as it needs, and
  the exit by some agent of each type (a `ValueError` naming the target or the exit).
  `RescueVectorEnv` steps these fields as this env does (masks, discoveries and
  observations included).

```python
from hadq_env import AgentType, Scenario, TargetKind, rescue_v0

scn = Scenario.from_ascii(
    "G.~~..\nG.~~.b\n..x..B\n.....@",
    terrain={"~": "water"},
    agent_types={"B": AgentType(passes=("~",), sense_radius=1), "G": AgentType(sense_radius=1)},
    target_kinds={"b": TargetKind(("B",)), "x": TargetKind(needs={"B": 1, "G": 1})},
    hidden_targets=True,
    rewards={"discover": 1.0},
)
env = rescue_v0.parallel_env(scn, obs_mode="grid")
observations, infos = env.reset(seed=0)
assert observations["G_0"].shape == (1 + 1 + 1 + 1 + 2 + 2 + 1, 4, 6)  # a water channel
assert {a: info["discovered"] for a, info in infos.items()} == {"G_0": 0, "G_1": 0, "B_0": 1}
assert infos["G_0"]["action_mask"].tolist() == [0, 1, 0, 1]
```

## Many environments at once

`hadq_env.vector.RescueVectorEnv(scenario, num_envs, *, obs_mode="flat", view_radius=None,
render_mode=None, roster="dynamic", seed=None, render_legend=False, **overrides)` steps `num_envs` copies of a scenario in lockstep
with numpy, one batched engine for the whole world (per-episode layouts and level sets, world
events, joins and recalls, ordered, timed and blocking kinds, terrain, passes, hidden targets
and needs per type), with the rules of this card:
arrays `(num_envs, n_agents, ...)` in `possible_agents` order, each agent's observation the
one this env gives it in the same `obs_mode` and `view_radius` (the same space, the same
errors), `roster` with the meaning it
has here, the row of an agent not yet joined or gone that of an inactive fixed-roster agent,
Gymnasium's `NEXT_STEP` autoreset, and environment `e` playing the episodes of this env
reset with `seed + e`, then without a seed. As here and in Gymnasium's vector envs,
`reset()` comes first: a `step` before it is a `ValueError` (the constructor's `seed` draws
the first episodes, which that `reset()` starts). `venv.state()` stacks every environment's
`state()`, `venv.action_masks()` gives the current masks, and `venv.episode_ended` says which
environments' episodes ended in the last step (with `roster="dynamic"` an agent that never
joined gets no flag, so the flags alone do not tell). With `render_mode="rgb_array"` or
`"ansi"`, `venv.render()` returns a tuple of every environment's frame, as Gymnasium's
`SyncVectorEnv` does, each the frame this env draws for that environment's state (see
Rendering; `metadata["render_modes"]` is `["rgb_array", "ansi"]`: a vector env opens no
window). See [performance.md](performance.md#rescuevectorenv).

## Rendering

- `"rgb_array"`: a `uint8` array `(R*40, W*40, 3)`, 40 px cells as in the paper's tkinter
  scene, drawn in numpy (no display needed). The paper's look (its section IV): agent types as
  squares (the first type yellow, the second green, then cyan, magenta, orange, purple, pink,
  brown), target kinds as triangles, joint targets (kinds with `needs >= 2`) as black circles,
  obstacles as black blocks, the exit as a blue circle, on a white background with thin grey
  grid lines. Colours say who does what, so a picture reads without a legend: a kind that one
  type clears alone is a triangle in that type's colour (when the type clears several kinds,
  in distinct shades of it: the kind of the type's own letter, `h` for `H`, in the colour
  itself, the others in letter order, darker steps down to half its brightness), a kind that
  any of several types clears alone a grey triangle. Every agent carries its type letter and
  its number (`H0` for `H_0`), every target its kind letter (in white on a joint circle, so
  several joint kinds are told apart); the letters are a 5 x 7 pixel font drawn by the
  renderer, the same pixels on every machine. Removed targets and
  agents that left through the exit are not drawn; an agent standing on a target is drawn
  over it. Debris that fell during the episode is drawn brown, so a person tells it from the
  map's black walls; targets that spawned are drawn like the others; agents not on the grid
  are not drawn. Rubble (a blocking kind) is an orange-brown hatched block with its kind's
  letter in white, told apart from walls, debris and victims. Every counted visit to a
  target not yet removed shows as a pip along the top of its cell, a disc 10 px across (8 px
  of the visitor's type colour in a 1 px black ring), drawn over an agent standing there, so
  the progress of a joint, ordered or timed target is visible.
- `render_legend=True` adds a legend strip of 64 px below the map to `"rgb_array"` and
  `"human"` frames, which are then `(R*40 + 64, W*40, 3)`: each agent type with its colour,
  each kind with its shape and colour and who clears it (`h: H` one type, `e: H/M` any of
  them alone, `x: H+M` together, `o: M>H` in that order, `x: 2 of H/M/D` two of them,
  `s: H+M in 3` within 3 steps), each terrain by its name with the types that pass it
  (`water: D/B`, `nobody` when no type does), the exit, the walls and, when the scenario
  lets debris fall, the debris. Entries fill up to three lines; those that do not fit a narrow map are
  left out and the last line ends with `...`. Off by default, so frames keep the shape above.
- Terrain is drawn under everything else, coloured by what it means, the same on every
  map: `~` water light blue, `%` collapsed floor dusty tan, `^` rock warm grey, `"` grass
  pale green, `,` mud brown, `:` sand, `*` fire salmon (`render.TERRAIN_MEANINGS`). A
  terrain whose name is a word of `render.TERRAIN_WORDS` (`river`, `rubble`, `lava`, ...)
  takes that meaning's colour whatever its character; any other character has its own
  colour of a palette of ten (`render.TERRAIN_PALETTE`), moved on to the next free one when
  another terrain of the map already has it (`render.terrain_colours(world)`). A hidden
  target not yet discovered is drawn faint (its sprite at 30% over the cell).
- `"ansi"`: the text map of the current state in the legend of [docs/scenarios.md](scenarios.md):
  agents shown by their type letter, present targets by their kind letter (`?` for a hidden
  target not yet discovered), terrain by its character.
- `"human"`: the `rgb_array` frame in a pygame window at `metadata["render_fps"]` (10)
  frames per second, drawn on `reset` and every `step`; `close()` closes it. pygame is
  imported only when the window opens (`import hadq_env` and the other modes never load
  it). If the user closes the window, later frames are dropped and the episode goes on.

`render()` without a `render_mode` warns and returns `None`. The metadata:

```python
from hadq_env import rescue_v0

assert rescue_v0.parallel_env().metadata == {
    "name": "rescue_v0",
    "render_modes": ["human", "rgb_array", "ansi"],
    "render_fps": 10,
    "is_parallelizable": True,
}
```

## Version History

- v0: initial release (0.1.0)
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any, TypeVar

from pettingzoo import AECEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from hadq_env.env import RescueParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]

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
