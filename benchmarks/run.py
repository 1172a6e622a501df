"""SeqReach's main job.

Until the paper benchmarks land, this prints the expert's success per arm and
depth: the ceiling every behavior-cloned agent is measured against.

    python benchmarks/run.py                 # quick: six source arms, 100 episodes per cell
    python benchmarks/run.py --arms all      # every arm of the table
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.expert_success import main  # noqa: E402

if __name__ == "__main__":
    main()
