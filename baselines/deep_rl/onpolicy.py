"""What the four on-policy learners of the benchmark (``ippo``, ``ippo_per_type``, ``mappo``,
``happo``) share, because it is truly the same in each: the networks' building blocks, the
masked categorical policy, the rollout on a :class:`~hadq_env.vector.RescueVectorEnv`, GAE,
the critic's global state and the evaluation policies (sampled and greedy), also of saved
weights (:func:`load_policies`). Their PPO update is in :mod:`baselines.deep_rl.ppo`.

Each learner's module has a ``build(env, config) -> dict[str, nn.Module]`` of its networks
(``"actor"``, ``"critic"``) whose ``"actor"`` maps observations ``(..., N, D)`` to logits
``(..., N, A)``; a run's weights are those modules' state dicts under the same names.

The update's inputs are :class:`FactoredRows`: the columns that are the same in every row of
a rollout (the fixed map of a grid view, most empty cells) are folded into the first layer's
bias, so its matrix product covers only the columns that vary (about a quarter of the paper's
map). That is the same function and gradient as the dense product, summed in another order.

Rows that carry no decision get no loss. A row ``(t, env, agent)`` is *live* when the agent
is on the grid (``infos["active"]``) and its environment is not being reset in that step
(Gymnasium's NEXT_STEP autoreset ignores the actions of an environment whose episode ended
in the previous step). Every loss is a mean over live rows only. An agent's trajectory ends
with the transition in which it terminates or truncates, or its environment's episode ends;
truncation at ``max_cycles`` is treated as an end (no bootstrap, as in cleanrl's PPO).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from baselines.benchmark.evaluation import Policies, TaskLike

__all__ = [
    "AgentRows",
    "Collector",
    "FactoredLinear",
    "FactoredRows",
    "Rollout",
    "TeamPairs",
    "TypeNets",
    "agent_advantages",
    "agent_rows",
    "eval_policies",
    "factor_rows",
    "gae",
    "global_state",
    "layer_init",
    "load_policies",
    "masked_logits",
    "mlp",
    "sampler",
    "seed_everything",
    "state_size",
    "team_advantages",
    "team_pairs",
]


def seed_everything(seed: int) -> None:
    """One thread and a fixed torch seed: a run's result depends on its seed only (also in a
    Ray worker or a process pool; numpy randomness comes from seeded generators)."""
    torch.set_num_threads(1)
    torch.manual_seed(seed)


def layer_init(layer: nn.Linear, std: float = float(np.sqrt(2)), bias: float = 0.0) -> nn.Linear:
    """cleanrl's orthogonal initialisation."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


@dataclass(frozen=True)
class FactoredRows:
    """Feature rows ``x`` (..., D) with the columns that are equal in every row factored out:
    ``shared`` (D,) holds their values (0 in the other columns), ``values`` (..., V) the
    other ``columns`` (V,). Indexing selects rows, as on ``x``."""

    shared: torch.Tensor
    columns: torch.Tensor
    values: torch.Tensor

    def __getitem__(self, index: Any) -> FactoredRows:
        if isinstance(index, torch.Tensor) and index.dtype == torch.long and index.dim() == 1:
            return FactoredRows(self.shared, self.columns, self.values.index_select(0, index))  # faster
        return FactoredRows(self.shared, self.columns, self.values[index])

    def __len__(self) -> int:
        return len(self.values)


def factor_rows(x: torch.Tensor) -> FactoredRows:
    """``x`` (..., D) as :class:`FactoredRows` (with no rows, every column counts as varying)."""
    flat = x.reshape(-1, x.shape[-1])
    if len(flat):
        same = torch.from_numpy((flat.numpy() == flat[0].numpy()).all(axis=0))  # torch's is slower
        shared = torch.where(same, flat[0], torch.zeros(()))
    else:
        same, shared = torch.zeros(x.shape[-1], dtype=torch.bool), x.new_zeros(x.shape[-1])
    columns = torch.nonzero(~same).flatten()
    return FactoredRows(shared, columns, x.index_select(-1, columns))


class FactoredLinear(nn.Linear):
    """``nn.Linear`` that also takes :class:`FactoredRows`: ``W[:, columns] @ values + (W @ shared
    + b)``, the dense layer's value and gradients, with a product over the varying columns
    only."""

    def forward(self, x: torch.Tensor | FactoredRows) -> torch.Tensor:
        if isinstance(x, torch.Tensor):
            return super().forward(x)
        return F.linear(
            x.values, self.weight.index_select(1, x.columns), F.linear(x.shared, self.weight, self.bias)
        )


def mlp(n_in: int, hidden: int, n_out: int, out_std: float) -> nn.Sequential:
    """Two tanh hidden layers, the output layer scaled by ``out_std`` (0.01 for logits, 1 for
    values, as in cleanrl); the first layer also takes :class:`FactoredRows`."""
    return nn.Sequential(
        layer_init(FactoredLinear(n_in, hidden)),
        nn.Tanh(),
        layer_init(nn.Linear(hidden, hidden)),
        nn.Tanh(),
        layer_init(nn.Linear(hidden, n_out), std=out_std),
    )


class TypeNets(nn.Module):
    """One network per agent type: ``forward`` maps ``(..., N, D)`` to ``(..., N, out)``,
    each agent's rows through its type's network."""

    def __init__(self, agent_type: Sequence[int], make: Callable[[], nn.Module]) -> None:
        super().__init__()
        types = torch.as_tensor(list(agent_type))
        self.agent_type = types  # (N,): each agent's type
        self.n_types = int(types.max()) + 1
        self.nets = nn.ModuleList(make() for _ in range(self.n_types))
        self.agents = [torch.nonzero(types == t).flatten() for t in range(self.n_types)]

    def forward(self, x: torch.Tensor | FactoredRows) -> torch.Tensor:
        parts = [
            (idx, net(x[..., idx, :])) for idx, net in zip(self.agents, self.nets, strict=True) if len(idx)
        ]
        first = parts[0][1]
        out = first.new_empty(*first.shape[:-2], sum(len(idx) for idx, _ in parts), first.shape[-1])
        for idx, y in parts:
            out[..., idx, :] = y
        return out


def masked_logits(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Illegal actions get a logit of -1e8: probability 0, and no NaN in the entropy."""
    return torch.where(mask, logits, torch.full_like(logits, -1e8))


def global_state(venv: Any, obs: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The critic's input ``(num_envs, C_s * rows * cols)``: ``venv.state()`` (each env's
    ``parallel_env(...).state()``: obstacles, exit, one channel per agent type, one per
    target kind) when the vector env has it.

    Fallback for a vector env without ``state()``: the same channels rebuilt from the
    ``grid`` observations ``obs`` (E, N, C, rows, cols): obstacles and exit from any agent's
    view, each type's agents from the or of every agent's ``agents:<type>`` channel plus each
    active agent's own ``self`` channel (an agent does not see itself in its type channel),
    targets from the or of every agent's target channels (an agent off the grid may see
    nothing in the dynamic world). It differs from ``state()`` only in that rubble is not
    drawn as an obstacle."""
    if hasattr(venv, "state"):
        s = np.array(venv.state(), np.float32)  # a copy: the rollout keeps it
        return s.reshape(len(s), -1)
    w = venv.world
    n_types, n_kinds = len(w.types), len(w.kinds)
    e = obs.shape[0]
    agents = obs[:, :, 3 : 3 + n_types].max(axis=1)
    own = obs[:, :, 2] * active[:, :, None, None]  # (E, N, rows, cols)
    types = np.asarray(w.agent_type)
    for t in range(n_types):
        if (types == t).any():
            agents[:, t] = np.maximum(agents[:, t], own[:, types == t].max(axis=1))
    out = np.concatenate(
        [
            obs[:, :, 0:2].max(axis=1),
            agents,
            obs[:, :, 3 + n_types : 3 + n_types + n_kinds].max(axis=1),
        ],
        axis=1,
    )
    return out.reshape(e, -1).astype(np.float32, copy=False)


def state_size(env: Any) -> int:
    """The length of :func:`global_state`'s rows for ``env``: its ``state_space``'s size, or
    the fallback's channels (obstacles, exit, types, target kinds) over the ``grid`` view's
    cells."""
    if hasattr(env, "state_space"):
        return int(np.prod(env.state_space.shape))
    w = env.world
    return (2 + len(w.types) + len(w.kinds)) * int(np.prod(env.single_observation_space.shape[1:]))


@dataclass
class Rollout:
    """``T`` lockstep steps of ``E`` environments with ``N`` agents; ``obs`` and ``state``
    are flat features. ``next_*``: after the last step, for the bootstrap."""

    obs: torch.Tensor  # (T, E, N, D)
    mask: torch.Tensor  # (T, E, N, A) bool
    actions: torch.Tensor  # (T, E, N) long
    logp: torch.Tensor  # (T, E, N)
    rewards: torch.Tensor  # (T, E, N), scaled
    live: torch.Tensor  # (T, E, N) bool
    done: torch.Tensor  # (T, E, N) bool: the agent's trajectory ends with this transition
    env_done: torch.Tensor  # (T, E) bool: the environment's episode ends with it
    state: torch.Tensor | None  # (T, E, S) with ``with_state``
    next_obs: torch.Tensor  # (E, N, D)
    next_live: torch.Tensor  # (E, N) bool
    next_state: torch.Tensor | None  # (E, S)


PolicyFn = Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
"""``(obs (E, N, D), mask (E, N, A)) -> (actions (E, N), log-probabilities (E, N))``."""


def sampler(actor: Callable[[torch.Tensor], torch.Tensor]) -> PolicyFn:
    """The training policy of ``actor`` (observations to logits): a legal action drawn from
    its distribution (torch's generator), with its log-probability."""

    def act(obs: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        dist = torch.distributions.Categorical(logits=masked_logits(actor(obs), mask))
        actions = dist.sample()
        return actions, dist.log_prob(actions)

    return act


class Collector:
    """Steps one training :class:`~hadq_env.vector.RescueVectorEnv` (``grid`` observations)
    and keeps what crosses rollouts: the last observation and which envs reset next."""

    def __init__(self, env: Any, seed: int, *, with_state: bool = False, reward_scale: float = 1.0) -> None:
        self.env = env
        self.with_state = with_state
        self.reward_scale = reward_scale
        obs, infos = env.reset(seed=seed)
        self.n_envs, self.n_agents = obs.shape[:2]
        self._obs, self._infos = obs, infos
        self._resetting = np.zeros(self.n_envs, bool)

    def _live(self) -> np.ndarray:
        return self._infos["active"].astype(bool) & ~self._resetting[:, None]

    def _mask(self) -> np.ndarray:
        mask = self._infos["action_mask"].astype(bool)
        mask[..., 0] |= ~mask.any(axis=-1)  # never a row without a legal action
        return mask

    def _state(self) -> np.ndarray:
        return global_state(self.env, self._obs, self._infos["active"])

    def features(self) -> torch.Tensor:
        """The observations as flat features, copied (the rollout keeps them, and nothing
        promises that the env does not reuse its arrays)."""
        return torch.tensor(self._obs.reshape(self.n_envs, self.n_agents, -1), dtype=torch.float32)

    def collect(self, steps: int, policy: PolicyFn) -> Rollout:
        obs_l, mask_l, act_l, logp_l, rew_l, live_l, done_l, env_done_l, state_l = ([] for _ in range(9))
        for _ in range(steps):
            feat = self.features()
            mask = torch.from_numpy(self._mask())
            live = self._live()
            if self.with_state:
                state_l.append(torch.from_numpy(self._state()))
            with torch.no_grad():
                actions, logp = policy(feat, mask)
            obs, rewards, terminated, truncated, infos = self.env.step(actions.numpy())
            ended = terminated | truncated
            env_end = self.env.episode_ended  # not every agent has a flag (one that never joined)
            obs_l.append(feat)
            mask_l.append(mask)
            act_l.append(actions)
            logp_l.append(logp)
            rew_l.append(torch.from_numpy(np.asarray(rewards, np.float32) * self.reward_scale))
            live_l.append(torch.from_numpy(live))
            done_l.append(torch.from_numpy(ended | env_end[:, None]))
            env_done_l.append(torch.from_numpy(env_end))
            self._resetting = env_end
            self._obs, self._infos = obs, infos
        return Rollout(
            obs=torch.stack(obs_l),
            mask=torch.stack(mask_l),
            actions=torch.stack(act_l),
            logp=torch.stack(logp_l),
            rewards=torch.stack(rew_l),
            live=torch.stack(live_l),
            done=torch.stack(done_l),
            env_done=torch.stack(env_done_l),
            state=torch.stack(state_l) if self.with_state else None,
            next_obs=self.features(),
            next_live=torch.from_numpy(self._live()),
            next_state=torch.from_numpy(self._state()) if self.with_state else None,
        )


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    live: torch.Tensor,
    done: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation over time (axis 0) for streams that skip rows that
    are not live: a stream's next value is that of its next live row (``next_value`` after
    the rollout, 0 where not live then); ``done`` cuts it. Returns ``(advantages, returns)``,
    0 on rows that are not live."""
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    nxt = next_value
    for t in reversed(range(len(rewards))):
        keep = 1.0 - done[t].float()
        delta = rewards[t] + gamma * nxt * keep - values[t]
        g = delta + gamma * lam * keep * last
        adv[t] = torch.where(live[t], g, torch.zeros_like(g))
        last = torch.where(live[t], g, last)
        nxt = torch.where(live[t], values[t], nxt)
    return adv, adv + values * live.float()


def agent_advantages(
    ro: Rollout, critic: Callable[[torch.Tensor], torch.Tensor], gamma: float, lam: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Each agent's own trajectory (the IPPO learners): GAE of its reward against the critic's
    ``V(o_i)``, ``(advantages, returns)`` of shape ``(T, E, N)``."""
    with torch.no_grad():
        values = critic(ro.obs).squeeze(-1)
        next_value = critic(ro.next_obs).squeeze(-1) * ro.next_live
    return gae(ro.rewards, values, ro.live, ro.done, next_value, gamma, lam)


def team_advantages(
    ro: Rollout, critic: Callable[[torch.Tensor], torch.Tensor], gamma: float, lam: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The team's trajectory (MAPPO, HAPPO): the rewards summed over agents against the
    centralised critic's ``V(s)``, live while any agent is, cut when the env's episode ends.
    ``(team_live, advantages, returns)``, each ``(T, E)``."""
    assert ro.state is not None
    assert ro.next_state is not None
    team_live = ro.live.any(dim=-1)
    with torch.no_grad():
        values = critic(ro.state).squeeze(-1)
        next_value = critic(ro.next_state).squeeze(-1) * ro.next_live.any(dim=-1)
    advantages, returns = gae(ro.rewards.sum(dim=-1), values, team_live, ro.env_done, next_value, gamma, lam)
    return team_live, advantages, returns


@dataclass(frozen=True)
class AgentRows:
    """What the update reads of a rollout: its live ``(step, env, agent)`` rows (the IPPO
    learners), each with its observation features, mask, action, old log-probability,
    advantage and return; ``len`` counts the rows."""

    obs: FactoredRows  # (R, D)
    mask: torch.Tensor  # (R, A) bool
    actions: torch.Tensor  # (R,)
    logp: torch.Tensor  # (R,)
    adv: torch.Tensor  # (R,)
    ret: torch.Tensor  # (R,)

    def __len__(self) -> int:
        return len(self.actions)


def agent_rows(ro: Rollout, obs: torch.Tensor, advantages: torch.Tensor, returns: torch.Tensor) -> AgentRows:
    """The live rows of ``ro`` with their features ``obs`` (T, E, N, D) (the rollout's own or
    the network's inputs built from them) and :func:`agent_advantages`' ``(advantages, returns)``."""
    live = ro.live.reshape(-1)
    return AgentRows(
        obs=factor_rows(obs.reshape(-1, obs.shape[-1])[live]),
        mask=ro.mask.reshape(-1, ro.mask.shape[-1])[live],
        actions=ro.actions.reshape(-1)[live],
        logp=ro.logp.reshape(-1)[live],
        adv=advantages.reshape(-1)[live],
        ret=returns.reshape(-1)[live],
    )


@dataclass(frozen=True)
class TeamPairs(AgentRows):
    """What the update of the team learners (MAPPO, HAPPO) reads of a rollout: its ``(step,
    env)`` pairs in which some agent acts, each with every agent's features, mask, action and
    old log-probability (``(P, N, ...)``), which of them are ``live`` (1.0) and the pair's
    global ``state``, team advantage and return."""

    live: torch.Tensor  # (P, N) float
    state: FactoredRows  # (P, S)


def team_pairs(
    ro: Rollout, team_live: torch.Tensor, advantages: torch.Tensor, returns: torch.Tensor
) -> TeamPairs:
    """The pairs of ``ro`` in which some agent is live, from :func:`team_advantages`."""
    assert ro.state is not None
    pairs = team_live.reshape(-1)
    n_agents = ro.obs.shape[2]
    return TeamPairs(
        obs=factor_rows(ro.obs.reshape(-1, n_agents, ro.obs.shape[-1])[pairs]),
        mask=ro.mask.reshape(-1, n_agents, ro.mask.shape[-1])[pairs],
        actions=ro.actions.reshape(-1, n_agents)[pairs],
        logp=ro.logp.reshape(-1, n_agents)[pairs],
        live=ro.live.reshape(-1, n_agents)[pairs].float(),
        state=factor_rows(ro.state.reshape(-1, ro.state.shape[-1])[pairs]),
        adv=advantages.reshape(-1)[pairs],
        ret=returns.reshape(-1)[pairs],
    )


def eval_policies(logits_fn: Callable[[torch.Tensor], torch.Tensor]) -> Policies:
    """The evaluation policies of ``logits_fn(obs (E, N, D)) -> logits (E, N, A)``: ``sampled``
    (the policy as trained: a legal action drawn from its distribution with the evaluation's
    generator) and ``greedy`` (its most probable legal action)."""

    def logits(obs: np.ndarray, infos: dict[str, np.ndarray]) -> torch.Tensor:
        feat = torch.from_numpy(obs.reshape(obs.shape[0], obs.shape[1], -1))
        mask = torch.from_numpy(infos["action_mask"].astype(bool))
        with torch.no_grad():
            return masked_logits(logits_fn(feat), mask)

    def sampled(obs: np.ndarray, infos: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        cdf = torch.softmax(logits(obs, infos).double(), dim=-1).cumsum(dim=-1).numpy()
        u = rng.random(cdf.shape[:-1])[..., None] * cdf[..., -1:]
        picked = (cdf <= u).sum(axis=-1)  # inverse CDF: the first action whose CDF exceeds u
        legal = infos["action_mask"].astype(bool)
        top = cdf.shape[-1] - 1 - legal[..., ::-1].argmax(axis=-1)  # the last legal action
        return np.minimum(picked, top)

    def greedy(obs: np.ndarray, infos: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        return logits(obs, infos).argmax(dim=-1).numpy()

    return {"sampled": sampled, "greedy": greedy}


def load_policies(algo: ModuleType, task: TaskLike, weights_path: str | Path, config: Any = None) -> Policies:
    """The evaluation policies of a saved run of the learner ``algo`` (its module) on ``task``:
    its actor rebuilt by ``algo.build`` (with ``config``, by default ``algo.Config()``; it must
    be the run's) and loaded from the run's weights (``seed<k>.pt``)."""
    config = config if config is not None else algo.Config()
    env = task.make_env(1, seed=0)
    try:
        actor = algo.build(env, config)["actor"]
    finally:
        env.close()
    actor.load_state_dict(torch.load(weights_path)["actor"])
    return eval_policies(actor)
