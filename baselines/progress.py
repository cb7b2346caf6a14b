"""The progress display of the long commands: a tqdm bar on a terminal, plain lines otherwise.

A tqdm bar redraws one line in place with carriage returns; written to a file or a CI log it
becomes one line thousands of bars long. So when the stream is not a terminal, :func:`progress`
prints one plain line each time another tenth of the work is done instead, and a last one
when it is all done::

    python -m baselines.reproduce: 40% 12/30 episodes, 0.4 s, ETA 0.6 s (1/3 runs, last ...)
    ...
    python -m baselines.reproduce: done, 30/30 episodes in 1.0 s (3/3 runs, last ...)

Both take ``update(n)`` and ``set_postfix_str(text)`` and are context managers, so a caller
does not tell them apart.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import Any, TextIO

__all__ = ["PlainProgress", "progress"]


def progress(
    total: int, *, unit: str, label: str, disable: bool = False, stream: TextIO | None = None
) -> Any:
    """A progress display of ``total`` ``unit``\\ s on ``stream`` (``sys.stderr``): tqdm's
    bar when the stream is a terminal, else :class:`PlainProgress` lines prefixed with
    ``label``; ``disable``: nothing is shown."""
    stream = sys.stderr if stream is None else stream
    if disable or _is_terminal(stream):
        from tqdm import tqdm

        return tqdm(total=total, unit=unit, disable=disable, dynamic_ncols=True, file=stream)
    return PlainProgress(total, unit=unit, label=label, stream=stream)


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class PlainProgress:
    """Progress as plain lines, one per tenth of ``total`` reached (the highest one reached
    when an update crosses several), each with the count, the elapsed time, the estimated
    time left and the last ``set_postfix_str`` text; a ``done`` line when the ``with`` block
    ends without an error."""

    def __init__(self, total: int, *, unit: str, label: str, stream: TextIO) -> None:
        self.total = total
        self.unit = unit
        self.label = label
        self.stream = stream
        self.n = 0
        self.postfix = ""
        self._tenths = 0  # tenths already printed
        self._started = time.perf_counter()

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        if kind is None:  # the last line: the counts and the postfix once the work is done
            elapsed = time.perf_counter() - self._started
            text = f"{self.label}: done, {self.n}/{self.total} {self.unit}s in {elapsed:.1f} s"
            self.stream.write(text + (f" ({self.postfix})" if self.postfix else "") + "\n")
            self.stream.flush()

    def set_postfix_str(self, text: str) -> None:
        self.postfix = text

    def update(self, n: int = 1) -> None:
        self.n += n
        tenths = 10 if self.total <= 0 else min(10, self.n * 10 // self.total)
        if tenths > self._tenths:
            self._tenths = tenths
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def line(self) -> str:
        """The line for the current count."""
        elapsed = time.perf_counter() - self._started
        percent = 100 if self.total <= 0 else min(100, self.n * 100 // self.total)
        text = f"{self.label}: {percent}% {self.n}/{self.total} {self.unit}s, {elapsed:.1f} s"
        if 0 < self.n < self.total:
            text += f", ETA {elapsed * (self.total - self.n) / self.n:.1f} s"
        return text + (f" ({self.postfix})" if self.postfix else "")
