"""PPO with one policy shared by every agent: SuperSuit + Stable-Baselines3.

``python -m baselines.sb3_ppo --help`` lists the options; the script is
:mod:`baselines.deep_rl.sb3_ppo`.
"""

from __future__ import annotations

from baselines.deep_rl.sb3_ppo import main

if __name__ == "__main__":
    main()
