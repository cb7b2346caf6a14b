"""Everything: the paper's three experiments and report, then every study beyond the paper.

``python -m baselines.all`` runs ``baselines.reproduce`` and then each study of
:data:`STUDIES` (``baselines.sensitivity``, ``scale``, ``dynamic``, ``ordered``), with the
options common to all of them (``--seeds``, ``--episodes``, ``--out``, ``--jobs``, ``--force``, ``--backend``,
``--no-progress``); an option left out takes each command's own default. All share ``--out``,
so a study reuses the runs the reproduction already made. A new study is one more line here.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from baselines.paper import experiments, sensitivity
from baselines.studies import dynamic, ordered, scale
from baselines.tabular.command import make_parser

STUDIES: dict[str, Callable[[Sequence[str]], int]] = {
    "reproduce": lambda argv: experiments.main(
        experiments.EXPERIMENTS, argv, prog="python -m baselines.reproduce", description=""
    ),
    "sensitivity": lambda argv: sensitivity.main(argv),
    "scale": lambda argv: scale.main(argv),
    "dynamic": lambda argv: dynamic.main(argv),
    "ordered": lambda argv: ordered.main(argv),
}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # Only the common options: parsed here first so a wrong one fails before any training.
    make_parser("python -m baselines.all", __doc__ or "", seeds=1, episodes=1, with_qconfig=False).parse_args(
        argv
    )
    for run in STUDIES.values():
        code = run(argv)
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
