"""Progress bars for long work (demo collection, BC epochs, evaluation, tuning), silenceable.

Every long-running public function takes ``progress``: True shows a bar, False
hides it, None (the default) shows it when stderr is a terminal, unless the
environment says ``SEQREACH_PROGRESS=0`` (the benchmark's workers set that).
"""

from __future__ import annotations

import os
import sys


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def enabled(progress: bool | None) -> bool:
    if progress is not None:
        return bool(progress)
    if os.environ.get("SEQREACH_PROGRESS", "").lower() in ("0", "off", "false", "no"):
        return False
    return sys.stderr.isatty()


def bar(total: int, desc: str, progress: bool | None = None, unit: str = "it"):
    """A tqdm bar, or one that shows nothing."""
    if not enabled(progress):
        return _Silent()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True)
