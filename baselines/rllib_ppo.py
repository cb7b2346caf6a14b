"""PPO with one policy per agent type: Ray RLlib, new API stack (RLModule, EnvRunner, Learner).

``python -m baselines.rllib_ppo --help`` lists the options; the script is
:mod:`baselines.deep_rl.rllib_ppo`.
"""

from __future__ import annotations

from baselines.deep_rl.rllib_ppo import main

if __name__ == "__main__":
    main()
