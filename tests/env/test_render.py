"""Rendering: rgb_array frames (shape, exact colours at known cells), ansi text, the human
window headless, and that pygame is loaded only by the human window."""

from __future__ import annotations

import string
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled
from pettingzoo.test import render_test

from hadq_env import Scenario, TargetKind, render, rescue_v0, scenarios
from hadq_env.core import World
from hadq_env.core import reset as core_reset
from hadq_env.env import RescueParallelEnv

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4

# 3 x 6: H and M start on the left, an obstacle, the exit top-right, an own target h and
# a joint target x (x is no agent type, so from_ascii makes it needs=2 for H and M).
SMALL_MAP = """
H.#..@
M.h.x.
......
"""

YELLOW = (255, 255, 0)
GREEN = (0, 255, 0)
CYAN = (0, 255, 255)
BLUE = (0, 0, 255)
BLACK = (0, 0, 0)
WHITE = (255, 255, 255)
RED = (255, 0, 0)


def px(frame: np.ndarray, y: int, x: int) -> tuple[int, ...]:
    return tuple(int(v) for v in frame[y, x])


def centre(frame: np.ndarray, row: int, col: int) -> tuple[int, ...]:
    return px(frame, row * 40 + 20, col * 40 + 20)


def square_fill(frame: np.ndarray, row: int, col: int) -> tuple[int, ...]:
    """Inside an agent's square (rows 10..35, columns 7..32 of its cell), left of its label."""
    return px(frame, row * 40 + 13, col * 40 + 10)


def triangle_fill(frame: np.ndarray, row: int, col: int) -> tuple[int, ...]:
    """Inside a target's triangle, above its letter."""
    return px(frame, row * 40 + 14, col * 40 + 20)


def block(frame: np.ndarray, row: int, col: int) -> np.ndarray:
    return frame[row * 40 : (row + 1) * 40, col * 40 : (col + 1) * 40]


def ink(cell: np.ndarray, colour=BLACK) -> np.ndarray:
    return (cell == colour).all(axis=-1)


def small_env(render_mode: str | None = "rgb_array", **kw):
    return rescue_v0.parallel_env(
        Scenario.from_ascii(SMALL_MAP, allow_stay=True, **kw), render_mode=render_mode
    )


@pytest.fixture
def headless(monkeypatch):
    """No display: SDL's dummy video driver, set before pygame initialises its display; and
    no waiting between frames, so human mode costs no wall time in tests."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    monkeypatch.setitem(RescueParallelEnv.metadata, "render_fps", 1000)


@pytest.mark.parametrize(
    ("scenario", "shape"),
    [
        (SMALL_MAP, (120, 240, 3)),
        ("H..\n...\n...\n...\n.M@\n", (200, 120, 3)),
        ("experiment1", (400, 400, 3)),
        ("experiment2", (400, 400, 3)),
        (scenarios.MAPS_DIR / "large_three_types.toml", (480, 640, 3)),
        (scenarios.MAPS_DIR / "corridor.toml", (120, 280, 3)),
    ],
)
@pytest.mark.parametrize("legend", [False, True])
def test_rgb_array_shape_and_dtype(scenario, shape, legend):
    if isinstance(scenario, str) and "\n" in scenario:
        scenario = Scenario.from_ascii(scenario)
    kw = {"render_legend": True} if legend else {}  # the default: no legend
    env = rescue_v0.parallel_env(scenario, render_mode="rgb_array", **kw)
    env.reset()
    frame = env.render()
    rows, cols, _ = shape
    assert frame.shape == ((rows + 64, cols, 3) if legend else shape)
    assert frame.dtype == np.uint8
    assert frame.flags.c_contiguous


def test_colours_at_known_cells():
    env = small_env()
    env.reset()
    frame = env.render()
    assert centre(frame, 0, 2) == BLACK  # obstacle block
    assert block(frame, 0, 2).max() == 0  # the whole cell is black
    assert centre(frame, 0, 5) == BLUE  # exit circle
    assert px(frame, 0 * 40 + 2, 5 * 40 + 2) == WHITE  # a circle, not a block
    assert square_fill(frame, 0, 0) == YELLOW  # first agent type H
    assert square_fill(frame, 1, 0) == GREEN  # second agent type M
    assert px(frame, 0 * 40 + 10, 0 * 40 + 7) == BLACK  # the squares' outline ...
    assert px(frame, 0 * 40 + 9, 0 * 40 + 7) == WHITE  # ... starts below the pip strip
    assert triangle_fill(frame, 1, 2) == YELLOW  # kind h, the one kind H clears: H's colour
    assert px(frame, 1 * 40 + 34, 2 * 40 + 20) == BLACK  # the triangle's outline
    assert px(frame, 1 * 40 + 8, 2 * 40 + 8) == WHITE  # above a triangle's flank: background
    assert px(frame, 1 * 40 + 33, 2 * 40 + 8) == YELLOW  # its base is wide
    assert px(frame, 1 * 40 + 20, 4 * 40 + 8) == BLACK  # joint target x, a black circle ...
    assert px(frame, 1 * 40 + 16, 4 * 40 + 13) == WHITE  # ... with its letter's top-left stroke
    assert centre(frame, 2, 3) == WHITE  # free cell
    assert px(frame, 40, 20) == render.GRID_COLOUR  # grid line between rows 0 and 1
    assert px(frame, 60, 40) == render.GRID_COLOUR  # grid line between columns 0 and 1
    assert px(frame, 119, 100) == render.GRID_COLOUR  # bottom border


# 3 x 8, three types: each has its own kind (h, m, d); H also clears e; any of M and D clears
# a alone; x is joint (two agents of H, M and D, as from_ascii derives it). Sorted, the kinds are a d e h m x.
THREE_TYPES = """
H.M.D..@
h.m.d.e.
..x..a..
"""


def three_types_env(**kw):
    scn = Scenario.from_ascii(
        THREE_TYPES, target_kinds={"e": TargetKind(("H",)), "a": TargetKind(("M", "D"))}
    )
    return rescue_v0.parallel_env(scn, render_mode="rgb_array", **kw)


def test_a_kind_takes_a_shade_of_the_colour_of_the_type_that_clears_it():
    env = three_types_env()
    env.reset()
    frame = env.render()
    assert [square_fill(frame, 0, c) for c in (0, 2, 4)] == [YELLOW, GREEN, CYAN]
    assert triangle_fill(frame, 1, 0) == YELLOW  # h: H's colour itself (its own letter first)
    assert triangle_fill(frame, 1, 6) == (128, 128, 0)  # e: H's second kind, half as bright
    assert triangle_fill(frame, 1, 2) == GREEN  # m
    assert triangle_fill(frame, 1, 4) == CYAN  # d: D's colour, whatever the letters' order
    assert triangle_fill(frame, 2, 5) == render.SHARED_COLOUR == (150, 150, 150)  # a: M or D
    assert px(frame, 2 * 40 + 20, 2 * 40 + 8) == BLACK  # x: a joint kind stays a black circle
    world = env.world
    assert world.kinds == ("a", "d", "e", "h", "m", "x")
    assert [render.kind_colour(world, k) for k in range(6)] == [
        (150, 150, 150),
        CYAN,
        render.shade(YELLOW, 1, 2),
        render.shade(YELLOW, 0, 2),
        GREEN,
        BLACK,
    ]
    assert render.shade(YELLOW, 1, 2) == (128, 128, 0)
    assert render.shade(GREEN, 1, 3) == (0, 191, 0)
    assert render.clearing_types(world, 0) == (1, 2)


def test_agents_and_targets_carry_their_letters():
    env = rescue_v0.parallel_env(Scenario.from_ascii("H.H.@\nM.h.."), render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert env.possible_agents == ["H_0", "H_1", "M_0"]
    big = render.text_mask("H", 2)
    assert big.shape == (14, 10)
    for col, number in ((0, "0"), (2, "1")):
        label = ink(block(frame, 0, col))[16:30, 12:28]  # letter 14 x 10, number 7 x 5 beside it
        np.testing.assert_array_equal(label[:, :10], big)
        np.testing.assert_array_equal(label[7:, 11:], render.text_mask(number))
        assert not label[:7, 10:].any()
    assert not np.array_equal(block(frame, 0, 0), block(frame, 0, 2))  # H0 and H1 differ
    np.testing.assert_array_equal(ink(block(frame, 1, 0))[16:30, 12:22], render.text_mask("M", 2))
    triangle = block(frame, 1, 2)  # h in black on H's yellow, low in the triangle
    np.testing.assert_array_equal(ink(triangle)[19:33, 15:25], render.text_mask("h", 2))
    assert triangle_fill(frame, 1, 2) == YELLOW


def test_text_mask_spaces_letters_by_one_column():
    mask = render.text_mask("H+1", 1)
    assert mask.shape == (7, 17)
    assert not mask[:, 5].any()
    assert not mask[:, 11].any()
    np.testing.assert_array_equal(mask[:, 6:11], render.text_mask("+"))
    assert render.text_mask("ab", 3).shape == (21, 33)


def test_joint_kinds_are_told_apart_by_their_letter():
    # 3 x 7: two joint kinds x and y (both need H and M), drawn as black circles with a white
    # letter; ansi tells them apart by letter, and so does rgb_array.
    text = """
    H..x..@
    M..y...
    .......
    """
    joint = TargetKind(("H", "M"), needs=2)
    env = rescue_v0.parallel_env(
        Scenario.from_ascii(text, target_kinds={"x": joint, "y": joint}), render_mode="rgb_array"
    )
    env.reset()
    frame = env.render()
    y, x = np.mgrid[0:40, 0:40] + 0.5
    circle = (y - 20) ** 2 + (x - 20) ** 2 <= 14**2  # pixel centres within radius 14
    x_cell, y_cell = block(frame, 0, 3), block(frame, 1, 3)
    for cell, letter in ((x_cell, "x"), (y_cell, "y")):
        white = (cell == WHITE).all(axis=-1)
        black = (cell == BLACK).all(axis=-1)
        glyph = render.glyph_mask(letter)
        assert not (glyph & ~circle).any()  # the letter sits inside the circle
        np.testing.assert_array_equal(white & circle, glyph)
        np.testing.assert_array_equal(black, circle & ~glyph)
    assert render.glyph_mask("x").sum() == 9 * 9  # 9 font pixels, each 3 x 3
    assert render.glyph_mask("y").sum() == 12 * 9
    # pixels that differ: x's lower-left stroke, y's right-hand stem
    assert tuple(x_cell[27, 12]) == WHITE
    assert tuple(y_cell[27, 12]) == BLACK
    assert tuple(x_cell[24, 24]) == BLACK
    assert tuple(y_cell[24, 24]) == WHITE
    assert env.world.kinds == ("x", "y")
    assert render.kind_colour(env.world, 0) == render.kind_colour(env.world, 1) == BLACK


def test_every_character_of_the_font_has_its_own_glyph():
    chars = string.ascii_letters + string.digits + " :+/>-.,()"
    masks = {ch: render.text_mask(ch).tobytes() for ch in chars}
    assert len(set(masks.values())) == len(chars)
    assert render.glyph_mask("x").shape == (40, 40)
    with pytest.raises(ValueError, match="no glyph for '\\?'"):
        render.text_mask("a?")


def test_removed_target_is_not_drawn():
    env = small_env()
    env.reset()
    empty = block(env.render(), 1, 3).copy()  # a free cell with the same grid lines
    for action in (RIGHT, DOWN, RIGHT):  # H walks onto h and clears it
        _, _, _, _, infos = env.step({"H_0": action, "M_0": STAY})
    assert int(infos["H_0"]["event"]) == 5  # CLEAR
    assert square_fill(env.render(), 1, 2) == YELLOW  # H stands there now
    env.step({"H_0": DOWN, "M_0": STAY})
    np.testing.assert_array_equal(block(env.render(), 1, 2), empty)


def test_partially_helped_target_stays_drawn():
    env = small_env()
    env.reset()
    for h_action, m_action in ((STAY, RIGHT), (STAY, RIGHT), (STAY, DOWN)):  # M helps h, moves on
        env.step({"H_0": h_action, "M_0": m_action})
    assert triangle_fill(env.render(), 1, 2) == YELLOW


def test_exited_agent_disappears():
    env = rescue_v0.parallel_env(Scenario.from_ascii(".H@\nM..\n"), render_mode="rgb_array")
    env.reset()
    h_colour = render.AGENT_COLOURS[0]
    label = render.text_mask("H", 2).sum() + render.text_mask("0").sum()
    assert (env.render() == h_colour).all(axis=-1).sum() == 22 * 22 - label  # inside the outline
    _, _, terms, _, _ = env.step({"H_0": RIGHT, "M_0": UP})
    assert terms["H_0"]
    frame = env.render()
    assert centre(frame, 0, 2) == BLUE
    assert not (frame == h_colour).all(axis=-1).any()
    assert square_fill(frame, 0, 0) == GREEN


def test_frames_do_not_alias_the_cached_background():
    scn = Scenario.from_ascii(SMALL_MAP)
    world = World.from_scenario(scn)
    state = core_reset(world)
    first = render.rgb_array(world, state)
    first[:] = 7
    second = render.rgb_array(world, state)
    assert centre(second, 2, 3) == WHITE
    assert second.flags.writeable
    np.testing.assert_array_equal(second, render.rgb_array(World.from_scenario(scn), state))


def test_ansi_text_after_a_few_steps():
    env = small_env(render_mode="ansi")
    env.reset()
    assert env.render() == "H.#..@\nM.h.x.\n......"
    env.step({"H_0": RIGHT, "M_0": DOWN})
    assert env.render() == ".H#..@\n..h.x.\nM....."
    env.step({"H_0": DOWN, "M_0": RIGHT})
    assert env.render() == "..#..@\n.Hh.x.\n.M...."
    env.step({"H_0": RIGHT, "M_0": RIGHT})  # H clears h
    assert env.render() == "..#..@\n..H.x.\n..M..."
    env.step({"H_0": RIGHT, "M_0": UP})  # M follows H into the cell H leaves
    assert env.render() == "..#..@\n..MHx.\n......"


@pytest.mark.usefixtures("headless")
def test_pettingzoo_render_test():
    render_test(lambda render_mode=None: rescue_v0.env(render_mode=render_mode))
    render_test(
        lambda render_mode=None: rescue_v0.env("experiment1", render_mode=render_mode, allow_stay=True)
    )


@pytest.mark.usefixtures("headless")
def test_human_mode_shows_the_frame_headless():
    import pygame

    env = small_env(render_mode="human")
    env.reset()
    assert env.render() is None
    env.step({"H_0": RIGHT, "M_0": DOWN})
    shown = pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)
    expected = render.rgb_array(env.world, env.core_state)
    np.testing.assert_array_equal(shown, expected)
    assert pygame.display.get_surface().get_size() == (240, 120)
    env.close()
    assert not pygame.display.get_init()
    env.close()  # closing twice is fine


@pytest.mark.usefixtures("headless")
def test_window_closed_by_the_user_drops_frames():
    import pygame

    window = render.Window(80, 40, fps=1000)
    frame = np.zeros((40, 80, 3), np.uint8)
    window.show(frame)
    with pytest.raises(ValueError, match=r"frame shape \(40, 40, 3\)"):
        window.show(np.zeros((40, 40, 3), np.uint8))
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    window.show(frame)
    assert not window.open
    window.show(frame)  # no error, nothing drawn
    window.close()


def test_human_mode_without_a_display_says_what_to_do(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "no-such-driver")
    with pytest.raises(RuntimeError, match="could not open a pygame window: no-such-driver not available"):
        render.Window(80, 40, fps=10)
    import pygame

    assert not pygame.display.get_init()


def test_human_mode_without_pygame_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # makes `import pygame` fail
    env = small_env(render_mode="human")
    with pytest.raises(DependencyNotInstalled, match="pip install pygame"):
        env.reset()


def test_render_without_mode_warns_and_returns_none():
    env = small_env(render_mode=None)
    env.reset()
    with pytest.warns(UserWarning, match="without specifying a render_mode"):
        assert env.render() is None


def test_unknown_render_mode_is_an_error():
    with pytest.raises(ValueError, match="render_mode"):
        small_env(render_mode="rgb")


def test_pygame_is_not_imported_by_the_package_or_headless_rendering():
    code = textwrap.dedent(
        """
        import sys
        import hadq_env
        from hadq_env import rescue_v0
        assert "pygame" not in sys.modules, "import hadq_env loaded pygame"
        for mode in ("rgb_array", "ansi"):
            env = rescue_v0.parallel_env(render_mode=mode, render_legend=True)
            env.reset()
            env.step({a: 3 for a in env.agents})
            env.render()
            env.close()
        assert "pygame" not in sys.modules, "headless rendering loaded pygame"
        assert "matplotlib" not in sys.modules, "rendering loaded matplotlib"
        print("ok")
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_rubble_is_hatched_brown_with_its_letter_and_progress_pips_show_counted_visits() -> None:
    scn = Scenario.from_ascii(
        "Mr.o.\nH...@",
        target_kinds={"r": TargetKind(("M",), blocking=True), "o": TargetKind(("M", "H"), order=("M", "H"))},
        allow_stay=True,
        shaping=0.0,
    )
    env = rescue_v0.parallel_env(scn, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    cell = frame[0:40, 40:80]  # the rubble at (0, 1)
    colours = {tuple(int(v) for v in px) for px in cell[4:36, 4:36].reshape(-1, 3)}
    assert colours == {render.RUBBLE_COLOUR, render.RUBBLE_HATCH_COLOUR, render.JOINT_LABEL_COLOUR}
    assert tuple(cell[20, 1]) == render.BACKGROUND  # the block is inset: walls fill their cell
    env = rescue_v0.parallel_env(scn.replace(layout=("M..o.", "H...@")), render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()[0:8, 120:160].copy()
    for _ in range(3):
        env.step({"M_0": 3, "H_0": 4})  # M reaches the ordered target: its first counted visit
    after = env.render()[0:40, 120:160]
    assert env.core_state.visitors == [1]
    assert tuple(after[4, 4]) == render.agent_colour(0)  # one pip, M's colour (first type)
    assert tuple(after[4, 11]) == tuple(before[4, 11])  # no second pip


def test_a_counted_visit_shows_as_a_pip_ten_pixels_across() -> None:
    scn = Scenario.from_ascii("H..x.\n.M..@\n", allow_stay=True, shaping=0.0)  # x: needs H and M
    env = rescue_v0.parallel_env(scn, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step({"H_0": RIGHT, "M_0": STAY})  # H stands on x: one counted visit of two
    assert env.core_state.visitors == [1]
    cell = block(env.render(), 0, 3)
    assert ink(cell, YELLOW)[:10].sum() == 52  # H's colour in the top strip: 8 px across
    assert ink(cell, YELLOW)[6, 2:10].all()
    assert ink(cell, YELLOW)[2:10, 6].all()
    for y, x in ((1, 5), (10, 5), (5, 1), (5, 10)):  # its black ring: 10 px across
        assert px(cell, y, x) == BLACK
    assert px(cell, 0, 5) == px(cell, 5, 0) == render.GRID_COLOUR
    assert px(cell, 11, 5) == px(cell, 5, 11) == WHITE
    assert render.PIP_DIAMETER == 10
    assert square_fill(env.render(), 0, 3) == YELLOW  # H, drawn under its pip


def test_legend_strip_below_the_map() -> None:
    env = three_types_env(render_legend=True)
    env.reset()
    frame = env.render()
    assert render.LEGEND_HEIGHT == 64
    assert frame.shape == (3 * 40 + 64, 8 * 40, 3)
    plain = three_types_env()
    plain.reset()
    np.testing.assert_array_equal(frame[:120], plain.render())  # the map is the same
    assert render.legend_items(env.world) == [
        "H",
        "M",
        "D",
        "a: M/D",
        "d: D",
        "e: H",
        "h: H",
        "m: M",
        "x: 2 of H/M/D",
        "exit",
    ]  # no walls on this map, no debris in this scenario
    strip = frame[120:]
    assert (strip[0] == render.GRID_COLOUR).all()
    # The first entry: H's square swatch (16 px at column 6, row 4) and its letter beside it.
    assert px(strip, 4 + 8, 6 + 8) == YELLOW
    assert px(strip, 4, 6) == BLACK  # its outline
    np.testing.assert_array_equal(ink(strip)[5:19, 26:36], render.text_mask("H", 2))
    colours = {tuple(int(v) for v in p) for p in strip.reshape(-1, 3)}
    kinds = {render.kind_colour(env.world, k) for k in range(len(env.world.kinds))}
    assert kinds | {YELLOW, GREEN, CYAN, BLUE} <= colours
    assert render.OBSTACLE_COLOUR == BLACK
    assert render.DEBRIS_COLOUR not in colours


def test_legend_names_walls_debris_and_every_rule_of_clearing() -> None:
    scn = Scenario.from_toml(scenarios.MAPS_DIR / "aftershock.toml")
    world = rescue_v0.parallel_env(scn).world
    assert render.legend_items(world) == ["H", "M", "h: H", "m: M", "x: H+M", "exit", "wall", "debris"]
    text = "MH.o.s.@\nDHr.t.q.\n"
    kinds = {
        "o": TargetKind(("M", "H"), order=("M", "H")),
        "s": TargetKind(("H", "M"), needs=2, within=3),
        "r": TargetKind(("M",), blocking=True),
        "t": TargetKind(("H", "M", "D"), needs=2),
        "q": TargetKind(("H",), needs=2),
    }
    world = rescue_v0.parallel_env(Scenario.from_ascii(text, target_kinds=kinds)).world
    assert world.types == ("M", "H", "D")  # the legend names types in this order
    assert render.legend_items(world)[3:] == [
        "o: M>H",
        "q: 2 of H",
        "r: M",
        "s: M+H in 3",
        "t: 2 of M/H/D",
        "exit",
    ]


def test_legend_on_a_narrow_map_ends_with_dots() -> None:
    env = three_types_env(render_legend=True, max_cycles=10)
    narrow = rescue_v0.parallel_env(
        Scenario.from_ascii("H.a\nMx@\n", target_kinds={"a": TargetKind(("H", "M"))}),
        render_mode="rgb_array",
        render_legend=True,
    )
    narrow.reset()
    frame = narrow.render()
    assert frame.shape == (80 + 64, 120, 3)
    assert len(render.legend_items(narrow.world)) == 5  # H, M, a: H/M, x: H+M, exit
    dots = render.text_mask("...", 2)
    found = [
        (y, x)
        for y in range(80, 144 - 14)
        for x in range(120 - dots.shape[1])
        if np.array_equal(ink(frame[y : y + 14, x : x + dots.shape[1]]), dots)
    ]
    assert len(found) == 1
    assert found[0][0] >= 80 + 40
    assert env.render_legend


def test_render_legend_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="render_legend must be True or False, got 'yes'"):
        rescue_v0.parallel_env(render_legend="yes")
    aec = rescue_v0.env(render_mode="rgb_array", render_legend=True)
    aec.reset()
    assert aec.render().shape == (464, 400, 3)
    assert rescue_v0.raw_env(render_legend=True).unwrapped.render_legend is True


def test_env_card_documents_the_legend_height() -> None:
    card = rescue_v0.__doc__ or ""
    assert f"a legend strip of {render.LEGEND_HEIGHT} px below the map" in card
    assert f"`(R*40 + {render.LEGEND_HEIGHT}, W*40, 3)`" in card


@pytest.mark.usefixtures("headless")
def test_human_window_shows_the_legend() -> None:
    import pygame

    env = rescue_v0.parallel_env(Scenario.from_ascii(SMALL_MAP), render_mode="human", render_legend=True)
    env.reset()
    assert pygame.display.get_surface().get_size() == (240, 120 + 64)
    shown = pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)
    np.testing.assert_array_equal(shown, render.rgb_array(env.world, env.core_state, legend=True))
    env.close()


def test_selected_agent_is_ringed_in_red() -> None:
    env = small_env()
    env.reset()
    world, state = env.world, env.core_state
    plain = render.rgb_array(world, state)
    ringed = render.rgb_array(world, state, selected=1)  # M_0 at (1, 0)
    changed = (plain != ringed).any(axis=-1)
    assert changed[40:80, 0:40].sum() == 38 * 38 - 32 * 32  # a ring 3 px wide inside the cell
    assert not changed[:40].any()
    assert not changed[80:].any()
    assert not changed[:, 40:].any()
    assert px(ringed, 41, 20) == px(ringed, 78, 1) == RED
    assert px(ringed, 44, 20) == px(plain, 44, 20)
    with pytest.raises(ValueError, match=r"selected=2 is no agent index \(0..1\)"):
        render.rgb_array(world, state, selected=2)


@pytest.mark.usefixtures("headless")
def test_play_one_at_a_time_rings_the_selected_agent() -> None:
    import pygame

    from hadq_env import play

    game = play.Play(small_env(), control="one")
    screen = play.Screen(game)

    def ring_at(row: int, col: int) -> bool:
        screen.draw(game)
        shown = pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)
        return px(shown, row * 40 + 2, col * 40 + 20) == RED

    try:
        assert game.selected == "H_0"
        assert ring_at(0, 0)
        assert not ring_at(1, 0)
        game.press(pygame.K_TAB)
        assert game.selected == "M_0"
        assert ring_at(1, 0)
        assert not ring_at(0, 0)
        game.press(pygame.K_DOWN)  # M moves to (2, 0): the ring goes with it
        assert ring_at(2, 0)
        assert not ring_at(1, 0)
        each = play.Play(small_env(), control="each")
        screen.draw(each)
        shown = pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)
        np.testing.assert_array_equal(shown[:120, :240], each.env.render())  # no ring
    finally:
        pygame.display.quit()


# ---------------------------------------------------------------------- terrain

# Every terrain character with a meaning, then two without: one cell of each on row 0.
MEANINGFUL = '~%^",:*'
TERRAIN_ROW = 'H~%^",:*=+@\nM.........x\n'


def terrain_frame(text: str, terrain: dict[str, str], **fields) -> tuple[np.ndarray, World]:
    env = rescue_v0.parallel_env(
        Scenario.from_ascii(text, terrain=terrain, **fields), render_mode="rgb_array", render_legend=True
    )
    env.reset(seed=0)
    return env.render(), env.world


def terrain_pixel(frame: np.ndarray, text: str, ch: str) -> tuple[int, ...]:
    r, c = next((r, row.index(ch)) for r, row in enumerate(text.splitlines()) if ch in row)
    return px(frame, r * 40 + 20, c * 40 + 20)


def test_terrain_is_coloured_by_its_meaning() -> None:
    assert {ch: meaning for ch, (meaning, _) in render.TERRAIN_MEANINGS.items()} == {
        "~": "water",
        "%": "collapsed floor",
        "^": "rock",
        '"': "grass",
        ",": "mud",
        ":": "sand",
        "*": "fire",
    }
    assert {ch: colour for ch, (_, colour) in render.TERRAIN_MEANINGS.items()} == {
        "~": (150, 200, 255),  # light blue
        "%": (215, 190, 160),
        "^": (180, 170, 165),
        '"': (170, 220, 150),
        ",": (185, 155, 115),
        ":": (235, 215, 155),
        "*": (255, 170, 130),
    }
    names = {ch: f"t{i}" for i, ch in enumerate(MEANINGFUL + "=+")}  # names that mean nothing
    frame, world = terrain_frame(TERRAIN_ROW, names)
    for ch in MEANINGFUL:
        assert terrain_pixel(frame, TERRAIN_ROW, ch) == render.TERRAIN_MEANINGS[ch][1], ch
    # The others by their place in !$&'()+-/;<=>?[\]_`{|}: "+" 6, "=" 11 (palette colour 1).
    assert terrain_pixel(frame, TERRAIN_ROW, "=") == render.TERRAIN_PALETTE[1] == (255, 220, 180)
    assert terrain_pixel(frame, TERRAIN_ROW, "+") == render.TERRAIN_PALETTE[6] == (200, 245, 200)
    assert render.terrain_colours(world) == {ch: terrain_pixel(frame, TERRAIN_ROW, ch) for ch in names}
    # Colours are distinct, and none is a colour of the map's other things.
    colours = list(render.TERRAIN_PALETTE) + [c for _, c in render.TERRAIN_MEANINGS.values()]
    assert len(set(colours)) == len(colours) == 17
    others = {
        render.BACKGROUND,
        render.GRID_COLOUR,
        render.DEBRIS_COLOUR,
        render.EXIT_COLOUR,
        render.RUBBLE_COLOUR,
    }
    assert not others & set(colours)


def test_a_terrain_colour_does_not_depend_on_the_other_terrains() -> None:
    # The complaint: water "~" beside collapsed floor "%" was drawn sand (the second colour in
    # sorted order), and "%" light blue.
    text = "H~%@\nM...\n"
    frame, _ = terrain_frame(
        text, {"~": "water", "%": "collapsed floor"}, agent_types={"H": {"passes": ["~", "%"]}}
    )
    assert terrain_pixel(frame, text, "~") == (150, 200, 255)
    assert terrain_pixel(frame, text, "%") == (215, 190, 160)
    alone, _ = terrain_frame("H~.@\nM...\n", {"~": "water"})
    assert terrain_pixel(alone, "H~.@\nM...\n", "~") == (150, 200, 255)
    for ch in "=+!":  # a character without a meaning keeps its own palette colour
        one = f"H{ch}.@\nM...\n"
        two = f"H{ch}~@\nM...\n"
        colour = render.terrain_colour(ch)
        assert terrain_pixel(terrain_frame(one, {ch: "x"})[0], one, ch) == colour
        assert terrain_pixel(terrain_frame(two, {ch: "x", "~": "y"})[0], two, ch) == colour


def test_a_terrain_named_by_a_meaning_takes_its_colour() -> None:
    text = "H=;@\nM...\n"
    frame, _ = terrain_frame(text, {"=": "River", ";": "lava"})
    assert terrain_pixel(frame, text, "=") == render.TERRAIN_MEANINGS["~"][1]
    assert terrain_pixel(frame, text, ";") == render.TERRAIN_MEANINGS["*"][1]
    assert render.terrain_colour("~", "lava") == render.TERRAIN_MEANINGS["*"][1]
    assert render.terrain_colour("~", "ice") == render.TERRAIN_MEANINGS["~"][1]


def test_two_terrains_without_meaning_on_one_palette_colour_are_told_apart() -> None:
    # "!" and "|" both fall on palette colour 0 (places 0 and 20 in the others' order).
    assert render.terrain_colour("!") == render.terrain_colour("|") == render.TERRAIN_PALETTE[0]
    text = "H!|@\nM...\n"
    frame, world = terrain_frame(text, {"!": "a", "|": "b"})
    assert terrain_pixel(frame, text, "!") == render.TERRAIN_PALETTE[0]
    assert terrain_pixel(frame, text, "|") == render.TERRAIN_PALETTE[1]
    assert render.terrain_colours(world) == {"!": render.TERRAIN_PALETTE[0], "|": render.TERRAIN_PALETTE[1]}


def test_legend_lists_every_terrain_with_the_types_that_pass_it() -> None:
    text = "H~%^.....@\nMD........\n"
    frame, world = terrain_frame(
        text,
        {"~": "water", "%": "collapsed_floor", "^": "rock"},
        agent_types={"M": {"passes": ["~"]}, "D": {"passes": ["#", "~", "%"]}},
    )
    assert render.legend_items(world) == [
        "H",
        "M",
        "D",
        "collapsed-floor: D",  # the font has no "_"
        "rock: nobody",
        "water: M/D",
        "exit",
    ]
    strip = frame[2 * 40 :]
    colours = {tuple(int(v) for v in p) for p in strip.reshape(-1, 3)}
    assert {(150, 200, 255), (215, 190, 160), (180, 170, 165)} <= colours  # the swatches
    flood = rescue_v0.parallel_env("flood").world
    assert render.legend_items(flood) == [
        "G",
        "D",
        "B",
        "b: B",
        "g: G",
        "x: G+B",
        "water: D/B",
        "exit",
        "wall",
    ]
