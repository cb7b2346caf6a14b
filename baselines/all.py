"""Everything: the paper's three experiments and report, then every study beyond the paper.

``python -m baselines.all`` runs ``baselines.reproduce`` and then each study
(``baselines.sensitivity``, ``scale``, ``dynamic``, ``ordered``), with the
options common to all of them (``--seeds``, ``--episodes``, ``--out``, ``--jobs``, ``--force``,
``--backend``, ``--no-progress``); an option left out takes each command's own default. All
share ``--out``, so a study reuses the runs the reproduction already made. A new study is one
more line here.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from baselines.paper import experiments, sensitivity
from baselines.studies import dynamic, ordered, scale
from baselines.tabular.command import make_parser

STUDIES: dict[str, tuple[Callable[[Sequence[str]], int], int, int]] = {
    "reproduce": (
        lambda argv: experiments.main(
            experiments.EXPERIMENTS, argv, prog="python -m baselines.reproduce", description=""
        ),
        experiments.DEFAULT_SEEDS,
        experiments.DEFAULT_EPISODES,
    ),
    "sensitivity": (sensitivity.main, sensitivity.DEFAULT_SEEDS, sensitivity.DEFAULT_EPISODES),
    "scale": (scale.main, scale.DEFAULT_SEEDS, scale.DEFAULT_EPISODES),
    "dynamic": (dynamic.main, dynamic.DEFAULT_SEEDS, dynamic.DEFAULT_EPISODES),
    "ordered": (ordered.main, ordered.DEFAULT_SEEDS, ordered.DEFAULT_EPISODES),
}
"""command -> (its main, its default number of seeds, its default training episodes per run)"""


def defaults_text() -> str:
    """The ``--help`` epilog: what ``--seeds`` and ``--episodes`` are when left out."""
    width = max(map(len, STUDIES))
    return "\n".join(
        [
            "each command's own defaults (an option left out takes them):",
            *(f"  {name:<{width}}  --seeds {s} --episodes {e}" for name, (_, s, e) in STUDIES.items()),
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # Only the common options: parsed here first so a wrong one fails before any training.
    parser = make_parser(
        "python -m baselines.all",
        __doc__ or "",
        seeds=None,
        episodes=None,
        with_qconfig=False,
        epilog=defaults_text(),
    )
    parser.parse_args(argv)
    for run, _, _ in STUDIES.values():
        code = run(argv)
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
