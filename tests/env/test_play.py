"""Keyboard play (``python -m hadq_env.play``): the session logic driven by key codes, and the
window driven headless (SDL's dummy video driver) by synthetic pygame key events."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from hadq_env import Event, Scenario, WorldEvent, play, rescue_v0, scenarios

# 3 x 6: H and M on the left, an obstacle, the exit top-right, an own target h, a joint x.
SMALL_MAP = """
H.#..@
M.h.x.
......
"""


def small_env(text: str = SMALL_MAP, **fields):
    scn = Scenario.from_ascii(text, shaping=0.0, **fields)
    return rescue_v0.parallel_env(scn, obs_mode="position", render_mode="rgb_array")


def positions(game: play.Play) -> dict[str, tuple[int, int]]:
    return {a: (int(i["position"][0]), int(i["position"][1])) for a, i in game.infos.items()}


@pytest.fixture
def display(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    pygame.display.init()
    pygame.event.clear()
    yield
    pygame.display.quit()


def post_keys(*keys: int) -> None:
    for key in keys:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key))


def test_each_agent_has_its_keys_and_all_move_once_each_has_chosen():
    game = play.Play(small_env())
    assert game.lines() == [
        "custom  step 0/200  control: each",
        " H_0  arrows                          return +0  obs 0",
        " M_0  WASD                            return +0  obs 6",
        "all move once each has chosen   r: reset   q/Esc: quit",
    ]
    game.press(pygame.K_RIGHT)  # H chooses right: nothing moves yet
    assert game.steps == 0
    assert game.pending == {"H_0": play.RIGHT}
    assert game.lines()[1].endswith("obs 0  chose right")
    game.press(pygame.K_s)  # M chooses down: both move
    assert game.steps == 1
    assert positions(game) == {"H_0": (0, 1), "M_0": (2, 0)}
    assert game.last == {"H_0": (-1.0, Event.MOVE), "M_0": (-1.0, Event.MOVE)}
    game.press(pygame.K_UP)  # H into the top boundary, M into the left one
    game.press(pygame.K_a)
    assert game.last == {"H_0": (-50.0, Event.BUMP), "M_0": (-50.0, Event.BUMP)}
    assert game.returns == {"H_0": -51.0, "M_0": -51.0}
    assert game.lines()[1:3] == [
        " H_0  arrows            -50 BUMP      return -51  obs 1",
        " M_0  WASD              -50 BUMP      return -51  obs 12",
    ]


def test_keys_of_the_same_agent_change_its_choice_and_other_keys_are_ignored():
    game = play.Play(small_env())
    game.press(pygame.K_RIGHT)
    game.press(pygame.K_DOWN)  # H changes its mind
    game.press(pygame.K_i)  # a third key set, no third agent
    game.press(pygame.K_RETURN)  # stay, but this scenario has no stay action
    game.press(pygame.K_x)
    assert game.pending == {"H_0": play.DOWN}
    assert game.steps == 0


def test_stay_keys_with_allow_stay():
    game = play.Play(small_env(allow_stay=True))
    assert game.lines()[1:3] == [
        " H_0  arrows/Return                   return +0  obs 0",
        " M_0  WASD/E                          return +0  obs 6",
    ]
    game.press(pygame.K_RETURN)
    game.press(pygame.K_d)
    assert positions(game) == {"H_0": (0, 0), "M_0": (1, 1)}
    assert game.last == {"H_0": (-1.0, Event.STAY), "M_0": (-1.0, Event.MOVE)}


def test_one_agent_at_a_time_the_others_stay():
    game = play.Play(small_env(allow_stay=True), control="one")
    assert game.lines()[1:3] == [
        ">H_0  arrows/WASD                     return +0  obs 0",
        " M_0                                  return +0  obs 6",
    ]
    game.press(pygame.K_RIGHT)  # H moves, M stays
    assert positions(game) == {"H_0": (0, 1), "M_0": (1, 0)}
    assert game.last == {"H_0": (-1.0, Event.MOVE), "M_0": (-1.0, Event.STAY)}
    game.press(pygame.K_TAB)
    assert game.selected == "M_0"
    game.press(pygame.K_d)  # W A S D move the selected agent too
    assert positions(game) == {"H_0": (0, 1), "M_0": (1, 1)}
    game.press(pygame.K_RETURN)  # no stay key in this mode: nothing happens
    assert game.steps == 2
    game.press(pygame.K_TAB)
    assert game.selected == "H_0"


def test_one_agent_at_a_time_needs_the_stay_action():
    with pytest.raises(ValueError, match="allow_stay=True"):
        play.Play(small_env(), control="one")
    with pytest.raises(ValueError, match="control must be one of"):
        play.Play(small_env(), control="all")


def test_each_has_four_key_sets():
    five = "HMDRS.@\n.......\n"
    with pytest.raises(ValueError, match="4 key sets for 5 agents: use control='one'"):
        play.Play(small_env(five))
    game = play.Play(small_env(five, allow_stay=True), control="one")
    assert len(game.lines()) == 7


def test_exit_episode_end_report_and_reset(capsys):
    game = play.Play(small_env(".H@\nM..\n", allow_stay=True), control="one")
    game.press(pygame.K_RIGHT)  # H leaves through the exit; M is selected next
    assert game.finished == {"H_0": "exited"}
    assert game.selected == "M_0"
    assert game.lines()[1] == " H_0                   +100 EXIT      return +100  exited"
    for key in (pygame.K_RIGHT, pygame.K_RIGHT, pygame.K_UP):  # M: right, right, up onto the exit
        game.press(key)
    assert game.over
    assert game.returns == {"H_0": 100.0, "M_0": 97.0}  # M: stay, move, move, exit
    assert game.lines()[-1] == "episode over: r resets, q quits"
    assert capsys.readouterr().out == "custom: 4 steps, returns H_0 +100, M_0 +97\n"
    game.press(pygame.K_LEFT)  # the episode is over: moves do nothing
    assert game.steps == 4
    game.press(pygame.K_r)
    assert capsys.readouterr().out == ""  # already reported
    assert (game.steps, game.returns, game.finished, game.selected) == (
        0,
        {"H_0": 0.0, "M_0": 0.0},
        {},
        "H_0",
    )
    assert positions(game) == {"H_0": (0, 1), "M_0": (1, 0)}
    assert game.press(pygame.K_q) is False
    assert capsys.readouterr().out == ""  # nothing played since the reset


def test_quit_reports_an_unfinished_episode(capsys):
    game = play.Play(small_env())
    game.press(pygame.K_RIGHT)
    game.press(pygame.K_s)
    assert game.press(pygame.K_ESCAPE) is False
    assert not game.running
    assert capsys.readouterr().out == "custom: 1 step, returns H_0 -1, M_0 -1\n"


@pytest.mark.usefixtures("display")
def test_window_shows_the_frame_and_the_panel():
    game = play.Play(small_env())
    screen = play.Screen(game)
    screen.draw(game)
    surface = pygame.display.get_surface()
    assert surface.get_size() == (play.MIN_WIDTH, 120 + play.PANEL_LINE * 5)
    shown = pygame.surfarray.array3d(surface).transpose(1, 0, 2)
    np.testing.assert_array_equal(shown[:120, :240], game.env.render())
    panel = shown[120:]
    assert (panel == 0).all(axis=-1).any()  # black text on the white panel
    assert (shown[:120, 240:] == 255).all()  # white beside the narrow map


@pytest.mark.usefixtures("display")
def test_run_reads_synthetic_key_events_until_q():
    game = play.Play(small_env())
    post_keys(pygame.K_RIGHT, pygame.K_s, pygame.K_DOWN, pygame.K_d, pygame.K_q, pygame.K_LEFT)
    assert play.run(game, fps=1000, max_frames=100) is game
    assert not game.running
    assert game.steps == 2  # the key after q is not read
    assert positions(game) == {"H_0": (1, 1), "M_0": (2, 1)}
    assert not pygame.display.get_init()


@pytest.mark.usefixtures("display")
def test_closing_the_window_quits():
    game = play.Play(small_env())
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    play.run(game, fps=1000, max_frames=100)
    assert not game.running


@pytest.mark.usefixtures("display")
def test_main_plays_a_toml_file_one_agent_at_a_time(capsys):
    # corridor.toml: "H.h.x.@" above "M..m..#". H walks right: move, clear h, move, a first
    # (counted) visit to the joint x, move; the horizon of 5 ends the episode. Distance
    # shaping (1.0) pays H +1 for every step closer to the exit; M stays (-1 a step).
    path = scenarios.MAPS_DIR / "corridor.toml"
    post_keys(*[pygame.K_RIGHT] * 5, pygame.K_q)
    argv = [str(path), "--control", "one", "--max-cycles", "5", "--fps", "1000"]
    assert play.main(argv, max_frames=100) == 0
    assert capsys.readouterr().out == "corridor: 5 steps, returns H_0 +11, M_0 -5\n"


def test_main_picks_the_control_by_the_number_of_agents(monkeypatch, tmp_path):
    chosen = []
    monkeypatch.setattr(play, "run", lambda game, **kw: chosen.append((game.control, game.stay_allowed)))
    play.main(["experiment2"])
    play.main(["experiment2", "--allow-stay"])
    play.main([str(scenarios.MAPS_DIR / "large_three_types.toml")])
    assert chosen == [("each", False), ("each", True), ("each", False)]
    play.main(["experiment1", "--control", "one"])
    assert chosen[-1] == ("one", True)
    five = tmp_path / "five.toml"
    five.write_text(Scenario.from_ascii("HMDRS.@\n.......\n").to_toml(), encoding="utf-8")
    play.main([str(five)])  # more agents than key sets: one at a time
    assert chosen[-1] == ("one", True)


@pytest.mark.usefixtures("display")
def test_main_plays_flood_with_terrain_and_hidden_victims(capsys):
    # flood.toml's four agents each have their keys: G_0 arrows, D_0 W A S D, G_1 I J K L and
    # B_0 the numpad. One step of all four (the boat onto the water); with the team reward
    # every return is the team's, that of the same step in the environment.
    path = scenarios.MAPS_DIR / "flood.toml"
    post_keys(pygame.K_DOWN, pygame.K_s, pygame.K_i, pygame.K_KP8, pygame.K_q)
    assert play.main([str(path), "--fps", "1000"], max_frames=100) == 0
    env = rescue_v0.parallel_env(path)
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({"G_0": 1, "D_0": 1, "G_1": 0, "B_0": 0})
    assert infos["B_0"]["event"] is Event.MOVE
    total = rewards["G_0"]
    expected = f"flood: 1 step, returns G_0 {total:+g}, D_0 {total:+g}, G_1 {total:+g}, B_0 {total:+g}\n"
    assert capsys.readouterr().out == expected


def join_env():
    # H_1 enters at H_0's start at the end of step 1; M_0 is recalled at the end of step 2.
    events = [WorldEvent("join", agent_type="H", at=1), WorldEvent("leave", agent="M_0", at=2)]
    return small_env("H..@\nM...\n", events=events)


def test_agents_not_joined_yet_or_recalled_are_shown_inactive(capsys):
    game = play.Play(join_env())
    assert game.lines()[1:4] == [
        " H_0  arrows                          return +0  obs 0",
        " M_0  WASD                            return +0  obs 4",
        " H_1  IJKL                            return +0  inactive: not joined yet",
    ]
    game.press(pygame.K_l)  # H_1 is off the grid: its keys do nothing
    assert game.pending == {}
    game.press(pygame.K_RIGHT)
    game.press(pygame.K_d)  # H_0 and M_0 have chosen: a step, then H_1 joins
    assert game.lines()[1:4] == [
        " H_0  arrows             -1 MOVE      return -1  obs 1",
        " M_0  WASD               -1 MOVE      return -1  obs 5",
        " H_1  IJKL               +0 JOIN      return +0  obs 0",
    ]
    game.press(pygame.K_RIGHT)
    game.press(pygame.K_d)
    assert game.steps == 1  # H_1 is on the grid now: all three choose
    game.press(pygame.K_l)
    assert game.lines()[1:4] == [
        " H_0  arrows             -1 MOVE      return -2  obs 2",
        " M_0  WASD               -1 LEAVE     return -2  inactive: recalled",
        " H_1  IJKL               -1 MOVE      return -1  obs 1",
    ]
    game.press(pygame.K_RIGHT)  # M_0 is gone: H_0 and H_1 choose
    game.press(pygame.K_l)
    game.press(pygame.K_l)
    assert game.over
    assert game.lines()[1:4] == [
        " H_0  arrows                          return +98  exited",
        " M_0  WASD                            return -2  inactive: recalled",
        " H_1  IJKL             +100 EXIT      return +98  exited",
    ]
    assert capsys.readouterr().out == "custom: 4 steps, returns H_0 +98, M_0 -2, H_1 +98\n"
    game.press(pygame.K_r)
    assert game.lines()[3] == " H_1  IJKL                            return +0  inactive: not joined yet"


@pytest.mark.usefixtures("display")
def test_run_plays_a_join_map_through_the_key_loop(capsys, tmp_path):
    path = tmp_path / "join.toml"
    path.write_text(join_env().scenario.to_toml(), encoding="utf-8")
    keys = [pygame.K_RIGHT, pygame.K_d, pygame.K_RIGHT, pygame.K_d, pygame.K_l, pygame.K_RIGHT, pygame.K_l]
    post_keys(*keys, pygame.K_l, pygame.K_q)
    assert play.main([str(path), "--fps", "1000"], max_frames=100) == 0
    assert capsys.readouterr().out == "custom: 4 steps, returns H_0 +98, M_0 -2, H_1 +98\n"


@pytest.mark.usefixtures("display")
def test_run_plays_aftershock_one_agent_at_a_time():
    # aftershock.toml: H_1 joins at H's start at the end of step 25 (once H_0 has left it),
    # M_0 is recalled at the end of step 80. H_0 steps right, then down and up; from step
    # 25 on H_1 is selected (Tab twice) and bumps into the top edge and M_0's cell.
    env = rescue_v0.parallel_env(
        scenarios.MAPS_DIR / "aftershock.toml", obs_mode="position", render_mode="rgb_array", allow_stay=True
    )
    game = play.Play(env, control="one")
    assert game.lines()[3] == " H_1                                  return +0  inactive: not joined yet"
    post_keys(pygame.K_RIGHT, *[pygame.K_DOWN, pygame.K_UP] * 12)
    play.run(game, fps=1000, max_frames=5)
    assert game.steps == 25
    assert game.lines()[1:4] == [
        ">H_0  arrows/WASD        -2 MOVE      return -24  obs 1",
        " M_0                     -1 STAY      return -25  obs 12",
        " H_1                     +0 JOIN      return +0  obs 0",
    ]
    pygame.display.init()  # run closed the window: open it again
    post_keys(pygame.K_TAB, pygame.K_TAB, *[pygame.K_DOWN, pygame.K_UP] * 28)
    play.run(game, fps=1000, max_frames=5)
    assert (game.steps, game.selected) == (81, "H_1")
    assert game.lines()[1:4] == [
        " H_0                     -1 STAY      return -80  obs 1",
        " M_0                                  return -332  inactive: recalled",
        ">H_1  arrows/WASD       -50 BUMP      return -1680  obs 0",
    ]
    assert env.agents == ["H_0", "H_1"]


@pytest.mark.usefixtures("display")
@pytest.mark.parametrize("name", ["corridor", "corridor.toml"])
def test_main_plays_a_shipped_map_by_name(capsys, name):
    post_keys(*[pygame.K_RIGHT] * 5, pygame.K_q)
    argv = [name, "--control", "one", "--max-cycles", "5", "--fps", "1000"]
    assert play.main(argv, max_frames=100) == 0
    assert capsys.readouterr().out == "corridor: 5 steps, returns H_0 +11, M_0 -5\n"
