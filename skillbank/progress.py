"""Progress a person can read, for work that takes more than a moment: "what: done/total,
elapsed, about how long is left", said every few seconds (not for every item) and once at
the end. Where it goes is the caller's: a Dagster step's log, a terminal, a list in a test.
"""

from __future__ import annotations

import time
from collections.abc import Callable

EVERY_S = 5.0  # at most one line this often: enough to see it move, few enough to read


def clock(seconds: float) -> str:
    """``0:07``, ``2:15``, ``1:02:03``: how a person reads a duration."""
    minutes, secs = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


def remaining(elapsed: float, done: int, total: int) -> float | None:
    """Seconds left at the rate so far; None before anything is done."""
    if done <= 0 or total <= 0:
        return None
    return max(0.0, elapsed * (total - done) / done)


class Progress:
    """``advance()`` after each of ``total`` items of ``what``; ``say`` gets a line at most
    every ``every_s`` seconds and when the last item is done."""

    def __init__(
        self,
        what: str,
        total: int,
        say: Callable[[str], object],
        unit: str = "",
        every_s: float = EVERY_S,
        now: Callable[[], float] = time.monotonic,
    ):
        self.what, self.total, self.say, self.unit, self.every_s, self.now = what, total, say, unit, every_s, now
        self.done = 0
        self.started = self._said = now()

    def advance(self, n: int = 1) -> None:
        self.done += n
        at = self.now()
        if self.done >= self.total or at - self._said >= self.every_s:
            self._said = at
            self.say(self.line(at))

    def line(self, at: float | None = None) -> str:
        elapsed = (self.now() if at is None else at) - self.started
        unit = f" {self.unit}" if self.unit else ""
        text = f"{self.what}: {self.done}/{self.total}{unit}, {clock(elapsed)} elapsed"
        left = remaining(elapsed, self.done, self.total)
        if self.done < self.total and left is not None:
            text += f", about {clock(left)} left"
        return text
