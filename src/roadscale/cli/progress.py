"""Progress of long work: a tqdm bar on a terminal, and where the output is not one (a service's
journal, a CI log, a file) a plain line every ``PROGRESS_LINE_S`` seconds and one at the end,
instead of nothing (tqdm turns itself off there) or carriage-return noise."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

__all__ = ["PROGRESS_LINE_S", "LineProgress", "progress_bar"]

#: Seconds between progress lines where the output is not a terminal.
PROGRESS_LINE_S = 10.0


class LineProgress:
    """tqdm's interface (``update``, ``close``, a context manager) as lines on ``stream``: done of
    ``total`` (None: not known), the rate, and the time left where the total is known."""

    def __init__(
        self, total: int | None, desc: str, unit: str = "frame", every: float = PROGRESS_LINE_S, stream=None
    ):
        self.total, self.desc, self.unit, self.every = total, desc, unit, every
        self.stream = stream or sys.stderr
        self.count = self._shown = 0
        self.started = self._last = time.monotonic()
        self._closed = False

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, kind, value, traceback) -> bool:
        if kind is None:  # a failed run says why in its error line; no progress line after it
            self.close()
        self._closed = True
        return False

    def update(self, n: int = 1) -> None:
        self.count += n
        now = time.monotonic()
        if now - self._last >= self.every:
            self._last = now
            self._line(now)

    def close(self) -> None:
        if not self._closed and self.count != self._shown:
            self._line(time.monotonic())
        self._closed = True

    def _line(self, now: float) -> None:
        self._shown = self.count
        rate = self.count / max(now - self.started, 1e-9)
        done = f"{self.count}/{self.total}" if self.total else str(self.count)
        left = ""
        if self.total and rate > 0 and self.count < self.total:
            left = f", about {(self.total - self.count) / rate:.0f} s left"
        print(
            f"{self.desc}: {done} {self.unit}s, {rate:.1f} {self.unit}s/s{left}", file=self.stream, flush=True
        )


def progress_bar(total: int | None, desc: str, unit: str = "frame"):
    """A tqdm bar where stderr is a terminal, else a ``LineProgress``."""
    if sys.stderr.isatty():
        return tqdm(total=total, desc=desc, unit=unit)
    return LineProgress(total, desc, unit)
