"""Rendering: rgb_array frames (shape, exact colours at known cells), ansi text, the human
window headless, and that pygame is loaded only by the human window."""

from __future__ import annotations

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
BLUE = (0, 0, 255)
BLACK = (0, 0, 0)
WHITE = (255, 255, 255)


def centre(frame: np.ndarray, row: int, col: int) -> tuple[int, ...]:
    return tuple(int(v) for v in frame[row * 40 + 20, col * 40 + 20])


def block(frame: np.ndarray, row: int, col: int) -> np.ndarray:
    return frame[row * 40 : (row + 1) * 40, col * 40 : (col + 1) * 40]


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
def test_rgb_array_shape_and_dtype(scenario, shape):
    if isinstance(scenario, str) and "\n" in scenario:
        scenario = Scenario.from_ascii(scenario)
    env = rescue_v0.parallel_env(scenario, render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert frame.shape == shape
    assert frame.dtype == np.uint8
    assert frame.flags.c_contiguous


def test_colours_at_known_cells():
    env = small_env()
    env.reset()
    frame = env.render()
    assert centre(frame, 0, 2) == BLACK  # obstacle block
    assert block(frame, 0, 2).max() == 0  # the whole cell is black
    assert centre(frame, 0, 5) == BLUE  # exit circle
    assert tuple(frame[0 * 40 + 2, 5 * 40 + 2]) == WHITE  # a circle, not a block
    assert centre(frame, 0, 0) == YELLOW  # first agent type H
    assert centre(frame, 1, 0) == GREEN  # second agent type M
    assert tuple(frame[0 * 40 + 9, 0 * 40 + 9]) == BLACK  # the squares' outline
    assert centre(frame, 1, 2) == (220, 20, 60) == render.TARGET_COLOURS[0]  # kind h, a triangle
    assert tuple(frame[1 * 40 + 8, 2 * 40 + 8]) == WHITE  # above a triangle's flank: background
    assert tuple(frame[1 * 40 + 33, 2 * 40 + 8]) == render.TARGET_COLOURS[0]  # its base is wide
    assert centre(frame, 1, 4) == BLACK  # joint target x, a black circle ...
    assert tuple(frame[1 * 40 + 16, 4 * 40 + 13]) == WHITE  # ... with its letter's top-left stroke
    assert tuple(frame[1 * 40 + 20, 4 * 40 + 8]) == BLACK  # the circle's rim, left of the letter
    assert centre(frame, 2, 3) == WHITE  # free cell
    assert tuple(frame[40, 20]) == render.GRID_COLOUR  # grid line between rows 0 and 1
    assert tuple(frame[60, 40]) == render.GRID_COLOUR  # grid line between columns 0 and 1
    assert tuple(frame[119, 100]) == render.GRID_COLOUR  # bottom border


def test_palettes_are_distinct_for_three_types_and_many_kinds():
    text = """
    H.M.D..@
    a.b.c.d.
    ..x.....
    """
    scn = Scenario.from_ascii(
        text,
        target_kinds={k: TargetKind(("H",)) for k in "abcd"},
        rewards={"find": {t: {k: 1.0 for k in "abcd"} for t in "HMD"}},
    )
    env = rescue_v0.parallel_env(scn, render_mode="rgb_array")
    env.reset()
    frame = env.render()
    squares = [centre(frame, 0, c) for c in (0, 2, 4)]
    assert squares == [YELLOW, GREEN, render.AGENT_COLOURS[2]]
    triangles = [centre(frame, 1, c) for c in (0, 2, 4, 6)]
    assert triangles == list(render.TARGET_COLOURS[:4])
    assert centre(frame, 2, 2) == BLACK  # x is joint (needs=2)
    colours = squares + triangles + [BLUE, BLACK, WHITE, render.GRID_COLOUR]
    assert len(set(colours)) == len(colours)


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


def test_every_kind_letter_has_its_own_glyph():
    masks = {letter: render.glyph_mask(letter).tobytes() for letter in "abcdefghijklmnopqrstuvwxyz"}
    assert len(set(masks.values())) == 26
    with pytest.raises(ValueError, match="no glyph for 'H'"):
        render.glyph_mask("H")


def test_removed_target_is_not_drawn():
    env = small_env()
    env.reset()
    empty = block(env.render(), 1, 3).copy()  # a free cell with the same grid lines
    for action in (RIGHT, DOWN, RIGHT):  # H walks onto h and clears it
        _, _, _, _, infos = env.step({"H_0": action, "M_0": STAY})
    assert int(infos["H_0"]["event"]) == 5  # CLEAR
    assert centre(env.render(), 1, 2) == YELLOW  # H stands there now
    env.step({"H_0": DOWN, "M_0": STAY})
    np.testing.assert_array_equal(block(env.render(), 1, 2), empty)


def test_partially_helped_target_stays_drawn():
    env = small_env()
    env.reset()
    for h_action, m_action in ((STAY, RIGHT), (STAY, RIGHT), (STAY, DOWN)):  # M helps h, moves on
        env.step({"H_0": h_action, "M_0": m_action})
    assert centre(env.render(), 1, 2) == render.TARGET_COLOURS[0]


def test_exited_agent_disappears():
    env = rescue_v0.parallel_env(Scenario.from_ascii(".H@\nM..\n"), render_mode="rgb_array")
    env.reset()
    h_colour = render.AGENT_COLOURS[0]
    assert (env.render() == h_colour).all(axis=-1).sum() == 20 * 20  # H's square, inside its outline
    _, _, terms, _, _ = env.step({"H_0": RIGHT, "M_0": UP})
    assert terms["H_0"]
    frame = env.render()
    assert centre(frame, 0, 2) == BLUE
    assert not (frame == h_colour).all(axis=-1).any()
    assert centre(frame, 0, 0) == GREEN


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
            env = rescue_v0.parallel_env(render_mode=mode)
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
