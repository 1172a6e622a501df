"""Progress bars for long work (demo collection, BC epochs, evaluation, tuning), silenceable.

Every long-running public function takes ``progress``: True shows a bar, False
hides it, None (the default) leaves it to tqdm's ``disable=None``, which shows it
only when stderr is a terminal, unless the environment says ``SEQREACH_PROGRESS=0``
(the benchmark's workers set that; see :mod:`seqreach_gym.knobs`).
"""

from __future__ import annotations

import os

from tqdm import tqdm


def bar(total: int, desc: str, progress: bool | None = None, unit: str = "it") -> tqdm:
    """A tqdm bar; a disabled one (``progress=False`` or ``SEQREACH_PROGRESS=0``) draws nothing."""
    if progress is None and os.environ.get("SEQREACH_PROGRESS", "").lower() in ("0", "off", "false", "no"):
        progress = False
    disable = None if progress is None else not progress
    return tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True, disable=disable)
