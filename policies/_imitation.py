"""The one door to imitation: behavior cloning, rollouts, the trajectory types and the logger.

imitation is an extra (``seqreach-gym[imitation]`` on gymnasium 0.29; installed
without its requirements on gymnasium 1.x, see :mod:`seqreach_gym.compat`), so
every module of the suite imports it from here, and a missing imitation is one
:class:`~seqreach_gym.errors.MissingDependencyError` with the install line for
the stack at hand, not a bare ``ModuleNotFoundError`` from wherever it surfaced.
"""

from __future__ import annotations

from seqreach_gym.compat import require_imitation

require_imitation()

from imitation.algorithms import bc  # noqa: E402
from imitation.data import rollout  # noqa: E402
from imitation.data.types import DictObs, Trajectory  # noqa: E402
from imitation.util import logger  # noqa: E402

__all__ = ["DictObs", "Trajectory", "bc", "logger", "rollout"]
