"""Play the rescue grid with the keyboard: ``python -m hadq_env.play [SCENARIO]``, where
SCENARIO is what ``rescue_v0.parallel_env`` takes: a preset name, a shipped map's name
(``aftershock``) or a ``.toml`` file.

Two ways to control the agents (``--control``):

- ``each`` (the default for up to four agents): every agent has its own keys, in
  ``possible_agents`` order: arrows, then W A S D, then I J K L, then the numpad's 8 4 2 6;
  the stay keys (with ``allow_stay``) are Return, E, O and numpad 5. A move is only chosen
  until every agent still on the grid has chosen one; then all move at once, as in the
  environment, so collisions happen as they would for learners.
- ``one``: one agent at a time, moved with the arrows (or W A S D) and ringed in red on the
  map; Tab selects the next agent still on the grid. Every key press is one step in which
  the other agents stay put, so this mode turns ``allow_stay`` on (action ``4``) for the
  session.

Below the map a panel shows, per agent, its keys, the last step's reward and event, its
return and its observation (the integer in the tabular ``obs_mode`` values, the shape in
the others). An agent that has not joined yet (a ``join`` world event) is shown as
``inactive: not joined yet``, one recalled (``leave``) as ``inactive: recalled``; their
keys do nothing while they are off the grid. ``r`` resets the episode, ``q`` or Esc quits,
and so does closing the window. The episode's returns are printed when it ends, is reset or the window closes.

:class:`Play` holds the session and takes key codes, apart from the window, so that tests
drive it (and the window, with ``SDL_VIDEODRIVER=dummy``) with synthetic key events.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import pygame

from hadq_env import render, rescue_v0
from hadq_env.core import Event
from hadq_env.env import RescueParallelEnv
from hadq_env.observations import OBS_MODES

__all__ = ["ACTION_WORDS", "KEY_SETS", "Play", "Screen", "main", "run"]

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4
ACTION_WORDS = ("up", "down", "left", "right", "stay")

# One key set per agent in ``--control each``: (label, {key code: action}); the label's part
# after "/" names the stay key, shown only when the scenario allows stay.
KEY_SETS: tuple[tuple[str, dict[int, int]], ...] = (
    (
        "arrows/Return",
        {
            pygame.K_UP: UP,
            pygame.K_DOWN: DOWN,
            pygame.K_LEFT: LEFT,
            pygame.K_RIGHT: RIGHT,
            pygame.K_RETURN: STAY,
        },
    ),
    ("WASD/E", {pygame.K_w: UP, pygame.K_s: DOWN, pygame.K_a: LEFT, pygame.K_d: RIGHT, pygame.K_e: STAY}),
    ("IJKL/O", {pygame.K_i: UP, pygame.K_k: DOWN, pygame.K_j: LEFT, pygame.K_l: RIGHT, pygame.K_o: STAY}),
    (
        "numpad 8426/5",
        {pygame.K_KP8: UP, pygame.K_KP2: DOWN, pygame.K_KP4: LEFT, pygame.K_KP6: RIGHT, pygame.K_KP5: STAY},
    ),
)
CONTROLS = ("each", "one")
PANEL_LINE = 18  # px per panel line
MIN_WIDTH = 520  # px: the panel's lines fit even beside a narrow map


class Play:
    """One play session: the env, whose turn it is, and what the last step did.

    ``press(key)`` takes a pygame key code and returns ``False`` once the player quits."""

    def __init__(self, env: RescueParallelEnv, *, control: str = "each", seed: int | None = 0) -> None:
        if control not in CONTROLS:
            raise ValueError(f"control must be one of {CONTROLS}, got {control!r}")
        n_agents = len(env.possible_agents)
        if control == "each" and n_agents > len(KEY_SETS):
            raise ValueError(
                f"control='each' has {len(KEY_SETS)} key sets for {n_agents} agents: use control='one'"
            )
        if control == "one" and env.action_space(env.possible_agents[0]).n <= STAY:
            raise ValueError("control='one' needs the stay action for the other agents: allow_stay=True")
        self.env = env
        self.control = control
        self.seed = seed
        self.running = True
        self.reset(seed)

    @property
    def stay_allowed(self) -> bool:
        return bool(self.env.action_space(self.env.possible_agents[0]).n > STAY)

    def reset(self, seed: int | None = None) -> None:
        self.observations, self.infos = self.env.reset(seed=seed)
        self.steps = 0
        self.pending: dict[str, int] = {}
        self.last: dict[str, tuple[float, Event]] = {}
        self.returns = dict.fromkeys(self.env.possible_agents, 0.0)
        self.finished: dict[str, str] = {}  # agent -> "exited" or "truncated"
        self.selected = self.env.agents[0]
        self.reported = False

    @property
    def over(self) -> bool:
        return not self.env.agents

    def press(self, key: int) -> bool:
        """Handle one key press; ``False`` once the player has quit."""
        if key in (pygame.K_q, pygame.K_ESCAPE):
            self.quit()
        elif key == pygame.K_r:
            self.report()
            self.reset()
        elif self.over:
            pass
        elif self.control == "one":
            self._press_one(key)
        else:
            self._press_each(key)
        return self.running

    def quit(self) -> None:
        if self.running:
            self.report()
            self.running = False

    def _press_each(self, key: int) -> None:
        for agent, (_label, keys) in zip(self.env.possible_agents, KEY_SETS, strict=False):
            action = keys.get(key)
            if action is None or agent not in self.env.agents:
                continue
            if action == STAY and not self.stay_allowed:
                return
            self.pending[agent] = action
            if all(a in self.pending for a in self.env.agents):
                actions, self.pending = self.pending, {}
                self.step(actions)
            return

    def _press_one(self, key: int) -> None:
        live = self.env.agents
        if key == pygame.K_TAB:
            self.selected = live[(live.index(self.selected) + 1) % len(live)]
            return
        for _label, keys in KEY_SETS[:2]:
            action = keys.get(key)
            if action is not None and action != STAY:
                self.step({a: action if a == self.selected else STAY for a in live})
                return

    def step(self, actions: dict[str, int]) -> None:
        """One environment step with ``actions`` for every agent on the grid."""
        self.observations, rewards, terminations, truncations, self.infos = self.env.step(actions)
        self.steps += 1
        self.last = {a: (float(r), self.infos[a]["event"]) for a, r in rewards.items()}
        for agent, reward in rewards.items():
            self.returns[agent] += float(reward)
            if terminations[agent]:
                self.finished[agent] = "exited"
            elif truncations[agent]:
                recalled = self.infos[agent]["event"] == Event.LEAVE
                self.finished[agent] = "inactive: recalled" if recalled else "truncated"
        if self.selected not in self.env.agents and self.env.agents:
            self.selected = self.env.agents[0]
        if self.over:
            self.report()

    def report(self) -> None:
        """Print the episode's returns once (at its end, on reset or on quit)."""
        if self.reported or (self.steps == 0 and not self.over):
            return
        self.reported = True
        returns = ", ".join(f"{a} {r:+g}" for a, r in self.returns.items())
        steps = f"{self.steps} step{'' if self.steps == 1 else 's'}"
        print(f"{self.env.scenario.name}: {steps}, returns {returns}", flush=True)

    def lines(self) -> list[str]:
        """The panel's text, top to bottom."""
        scn = self.env.scenario
        lines = [f"{scn.name}  step {self.steps}/{scn.max_cycles}  control: {self.control}"]
        for i, agent in enumerate(self.env.possible_agents):
            if self.control == "each":
                keys = KEY_SETS[i][0] if self.stay_allowed else KEY_SETS[i][0].split("/")[0]
            else:
                keys = "arrows/WASD" if agent == self.selected else ""
            mark = ">" if self.control == "one" and agent == self.selected and not self.over else " "
            text = f"{mark}{agent:<4} {keys:<14}"
            if agent in self.last:
                reward, event = self.last[agent]
                text += f" {reward:+6g} {event.name:<9}"
            else:
                text += " " * 17
            text += f" return {self.returns[agent]:+g}"
            if agent in self.finished:
                text += f"  {self.finished[agent]}"
            elif agent not in self.observations:
                text += "  inactive: not joined yet"
            else:
                text += f"  obs {_describe(self.observations[agent])}"
                if agent in self.pending:
                    text += f"  chose {ACTION_WORDS[self.pending[agent]]}"
            lines.append(text)
        if self.over:
            lines.append("episode over: r resets, q quits")
        elif self.control == "one":
            lines.append("Tab: next agent   r: reset   q/Esc: quit")
        else:
            lines.append("all move once each has chosen   r: reset   q/Esc: quit")
        return lines


def _describe(observation: Any) -> str:
    if isinstance(observation, (int, np.integer)):
        return str(int(observation))
    return f"{np.shape(observation)}"


class Screen:
    """The pygame window: the ``rgb_array`` frame (in ``one`` control, the selected agent
    ringed in red) with the text panel below it."""

    def __init__(self, game: Play) -> None:
        pygame.display.init()
        pygame.font.init()
        pygame.display.set_caption(f"hadq-env play: {game.env.scenario.name}")
        self.font = pygame.font.Font(None, 20)
        frame = game.env.render()
        self.map_size = (frame.shape[1], frame.shape[0])
        panel = PANEL_LINE * (len(game.lines()) + 1)
        self.size = (max(self.map_size[0], MIN_WIDTH), self.map_size[1] + panel)
        self.surface = pygame.display.set_mode(self.size)

    def draw(self, game: Play) -> None:
        self.surface.fill((255, 255, 255))
        selected = game.env.possible_agents.index(game.selected) if game.control == "one" else None
        frame = render.rgb_array(game.env.world, game.env.core_state, selected=selected)
        image = pygame.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self.surface.blit(image, (0, 0))
        y = self.map_size[1] + PANEL_LINE // 2
        for line in game.lines():
            self.surface.blit(self.font.render(line, True, (0, 0, 0)), (6, y))
            y += PANEL_LINE
        pygame.display.flip()


def run(game: Play, *, fps: int = 30, max_frames: int | None = None) -> Play:
    """Show ``game`` in a window and play until the player quits (or after ``max_frames``
    frames, for tests); returns the game."""
    screen = Screen(game)
    clock = pygame.time.Clock()
    frames = 0
    try:
        while game.running and (max_frames is None or frames < max_frames):
            for event in pygame.event.get():
                if event.type == pygame.QUIT:
                    game.quit()
                elif event.type == pygame.KEYDOWN:
                    game.press(event.key)
            if game.running:
                screen.draw(game)
            clock.tick(fps)
            frames += 1
    finally:
        pygame.display.quit()
    return game


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m hadq_env.play", description="Play the rescue grid with the keyboard."
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default="experiment2",
        help="a preset name, a shipped map's name (aftershock, ...) or a .toml file (experiment2)",
    )
    parser.add_argument(
        "--obs",
        default="position",
        choices=OBS_MODES,
        help="obs_mode whose observations the panel shows (position)",
    )
    parser.add_argument("--control", choices=CONTROLS, default=None, help="each (<= 4 agents) or one")
    parser.add_argument("--allow-stay", action="store_true", help="add the stay action (always on for one)")
    parser.add_argument("--max-cycles", type=int, default=None, help="override the scenario's horizon")
    parser.add_argument("--seed", type=int, default=0, help="the first reset's seed (0)")
    parser.add_argument("--fps", type=int, default=30, help="window refresh rate (30)")
    return parser


def main(argv: Sequence[str] | None = None, *, max_frames: int | None = None) -> int:
    """The command: a mistake in the arguments (an unknown scenario, a bad map or TOML file,
    an option the scenario does not allow) prints its message and exits with status 2."""
    parser = _parser()
    args = parser.parse_args(argv)
    overrides: dict[str, Any] = {}
    if args.max_cycles is not None:
        overrides["max_cycles"] = args.max_cycles
    try:
        env = rescue_v0.parallel_env(args.scenario, obs_mode=args.obs, render_mode="rgb_array", **overrides)
        control = args.control or ("each" if len(env.possible_agents) <= len(KEY_SETS) else "one")
        if args.allow_stay or control == "one":
            env = rescue_v0.parallel_env(
                env.scenario.replace(allow_stay=True), obs_mode=args.obs, render_mode="rgb_array"
            )
        game = Play(env, control=control, seed=args.seed)
    except (ValueError, TypeError) as err:
        parser.error(str(err))
    run(game, fps=args.fps, max_frames=max_frames)
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
