"""The comparison of every learner: ``pursuit experiment learners`` (pursuit/learners/cli.py),
runnable from a checkout without installing.

    python scripts/compare_learners.py --out sweeps/learners --workers 2
    python scripts/compare_learners.py --out /tmp/tiny --tiny
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from pursuit.learners.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
