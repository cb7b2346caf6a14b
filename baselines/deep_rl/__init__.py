"""The deep-RL training scripts: PPO through Stable-Baselines3 (:mod:`.sb3_ppo`), Ray RLlib
(:mod:`.rllib_ppo`) and TorchRL (:mod:`.torchrl_ippo`).

Each script reads top to bottom in its file (config dataclass, train, evaluate, run); what they
share is here too: the env they build from their flags (:mod:`.env`) and how a run ends, the
learned policy against random ones written to ``results.json`` (:mod:`.training_report`). The
command line comes from :mod:`baselines.cli`. Torch and the RL libraries are imported inside
the functions that need them, so every module here imports without them.

The benchmark's own PyTorch learners (``python -m baselines.benchmark``, docs/benchmark.md)
are here too, one file each: :mod:`.ippo`, :mod:`.ippo_per_type`, :mod:`.mappo` and
:mod:`.happo`, with what they share in :mod:`.onpolicy` and :mod:`.ppo`. They import torch
at the top; the benchmark's registry imports them only when a run needs them.
"""
