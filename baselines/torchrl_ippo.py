"""Independent PPO (IPPO) with one policy per agent type: TorchRL.

``python -m baselines.torchrl_ippo --help`` lists the options; the script is
:mod:`baselines.deep_rl.torchrl_ippo`.
"""

from __future__ import annotations

from baselines.deep_rl.torchrl_ippo import main

if __name__ == "__main__":
    main()
