"""The progress bar over the trials and the figures, pages and live view a run asks for."""

from __future__ import annotations

import argparse
import io
import sys
from typing import Any


# -- progress, output files ------------------------------------------------------------------
class ProgressBar:
    """A tqdm bar over the trials on stderr, the last trial's RMS error beside it.

    Called after each trial with (trial, trials, its figures); a case of several runs (``replearn
    reproduce``) gets a bar per run (``numbered``: "ch2, run 2"). Used as a context manager,
    so the bar is closed (its line ended) before a table, an error or ``replearn:
    interrupted`` is printed. ``quiet``: no bar. Where stderr is not a terminal (a log file,
    a pipe) the bar is not redrawn: each run's bar is written once, as one line, when it closes.
    """

    #: tqdm's default layout with "trial k/n" (what the tests and a reader look for).
    FORMAT = (
        "{desc}: {percentage:3.0f}%|{bar}| trial {n_fmt}/{total_fmt} "
        "[{elapsed}<{remaining}, {rate_fmt}{postfix}]"
    )

    def __init__(self, label: str, quiet: bool, numbered: bool = False) -> None:
        self.label, self.quiet, self.numbered = label, quiet, numbered
        self.runs = 0
        self.bar: Any = None
        self.live = True

    def __call__(self, k: int, n: int, metrics: dict[str, float]) -> None:
        """Trial ``k`` of ``n`` finished with these figures."""
        if self.quiet:
            return
        if self.bar is not None and (k <= self.bar.n or n != self.bar.total):
            self.close()  # the next run of a case
        if self.bar is None:
            from tqdm import tqdm

            self.runs += 1
            desc = f"{self.label}, run {self.runs}" if self.numbered else self.label
            # Made after the first trial, which it counts as done before its clock starts
            # (tqdm's rate and time left are of the trials it saw).
            self.live = sys.stderr.isatty()
            self.bar = tqdm(
                total=n,
                initial=k,
                desc=desc,
                unit="trial",
                file=sys.stderr if self.live else io.StringIO(),
                dynamic_ncols=self.live,
                bar_format=self.FORMAT,
                postfix=f"RMS e {metrics['rms_error']:.3e}",
            )
        else:
            self.bar.set_postfix_str(f"RMS e {metrics['rms_error']:.3e}", refresh=False)
            self.bar.update(k - self.bar.n)
        if k >= n:
            self.close()

    def close(self) -> None:
        """End the bar's line (where it stands: a run stopped early keeps its count)."""
        if self.bar is not None:
            self.bar.close()
            if not self.live:
                print(str(self.bar), file=sys.stderr)  # its last state, on a line of its own
            self.bar = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def show_outputs(history_or_case: Any, args: argparse.Namespace) -> None:
    """--plot, --html, --view for a History (or a CaseResult's runs).

    Everything is written by then, so Ctrl-C while the live view serves just stops it.
    """
    if not (args.plot or args.html or args.view):
        return
    from replearn.viz import show

    try:
        show(history_or_case, plot=args.plot, html=args.html, view=args.view)
    except KeyboardInterrupt:
        if not args.view:
            raise
