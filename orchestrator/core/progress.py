"""Progress of a long run on stderr: a tqdm bar on a terminal; otherwise (a log file, CI) a line
every 10 % of the run or every 10 s, whichever comes first, for runs of 1000 steps or more."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """A ``progress(k, n, t)`` callback (step ``k`` of ``n``, simulated time ``t`` in s) labelled
    ``label``, counting in ``unit`` (default steps); call :meth:`close` when the run ends."""

    EVERY_S = 10.0

    def __init__(self, label: str, unit: str = "step"):
        self.label = label
        self.unit = unit
        self.units = unit + "s" if unit == "step" else unit
        self.bar = None
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()
        self.last = self.start
        self.next_line = 10

    def __call__(self, k: int, n: int, t: float) -> None:
        if self.tty:
            if self.bar is None:
                from tqdm import tqdm

                self.bar = tqdm(total=n, desc=self.label, unit=self.unit, file=sys.stderr, leave=False)
            self.bar.update(k - self.bar.n)
        elif n >= 1000 and (100 * k >= self.next_line * n or time.perf_counter() - self.last >= self.EVERY_S):
            self.last = time.perf_counter()
            print(
                f"{self.label}: {100 * k // n:3d} %  t={t:.4g} s  {k}/{n} {self.units}  "
                f"{time.perf_counter() - self.start:.1f} s wall",
                file=sys.stderr,
                flush=True,
            )
            self.next_line = 100 * k // n // 10 * 10 + 10

    def phase(self, text: str) -> None:
        """One line on what the run does next (starting the FMUs, writing the results)."""
        line = f"{self.label}: {text}"
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
