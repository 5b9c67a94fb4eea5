"""Prints the ways a Reacher run found, from its summary; fails unless both are.

python count_ways.py runs/reacher
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

summary = json.loads((Path(sys.argv[1]) / "summary.json").read_text())
modes = summary["analysis"]["modes"]
print("demonstrations:", modes["demonstrations"])
print("valid elites:  ", modes["valid_elites"])
print(f"{summary['rollouts_per_s']:.0f} rollouts per second")
if set(modes["valid_elites"] or {}) != {"elbow-up", "elbow-down"}:
    sys.exit("not both ways were found")
