"""Progress bars for long work: shown on a terminal, silent in logs and pipes.

One rule for every verb: a bar is drawn on stderr only when stderr is a terminal (as `tqdm`'s
own `disable=None` decides for `husky-sim run`), so redirected output and CI logs hold results,
not carriage-return noise. tqdm is imported only when a bar is made.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import IO, Any


def progress_wanted(stream: IO[str] | None = None) -> bool:
    """True when `stream` (default sys.stderr) is an interactive terminal."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty is not None and isatty())
    except (OSError, ValueError):  # a closed or detached stream
        return False


def progress_bar(
    iterable: Iterable | None = None,
    *,
    total: int | None = None,
    desc: str = "",
    unit: str = "it",
    enabled: bool = True,
    leave: bool = False,
) -> Any:
    """A tqdm bar on stderr (done / total, rate, ETA), disabled unless `enabled` and stderr is
    a terminal. Disabled, it still iterates and accepts update()/set_postfix() silently."""
    from tqdm import tqdm

    return tqdm(
        iterable,
        total=total,
        desc=desc,
        unit=unit,
        leave=leave,
        file=sys.stderr,
        disable=not (enabled and progress_wanted(sys.stderr)),
        dynamic_ncols=True,
    )


def progress_print(message: str) -> None:
    """Print a line to stdout without breaking a progress bar drawn on the terminal."""
    if progress_wanted(sys.stderr):
        from tqdm import tqdm

        tqdm.write(message, file=sys.stdout)
    else:
        print(message)
