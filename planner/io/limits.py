"""The largest plan-folder files a reader accepts [bytes] (every reader, the checker's too).

A plan of the 10,000 strokes a plan takes paints for hours: its plan.json is tens of MB,
its trajectory.csv 4.2 MB a minute.
"""

from __future__ import annotations

#: plan.json: ten times what the largest plan writes
MAX_PLAN_BYTES = 200_000_000
#: trajectory.csv: 8 hours of painting at 4.2 MB a minute
MAX_CSV_BYTES = 2_000_000_000
