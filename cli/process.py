"""What each jounce process sets for itself before it plans or writes.

What lives here: ``collect_rarely``, the cyclic garbage collector's setting of the main
process and of ``jounce plan``'s helper processes (the reader, the writers, the batch
workers). What does not: signals (``cli.output.as_helper_process``).

Planning a CAM program makes and drops millions of small containers (tuples, lists,
segments, caps) but almost no reference cycles: 50 objects were left for the collector
after 60,000 lines. At Python's default threshold (a young collection every 700 net
allocations) the collector still ran often enough to take about 3 % of the planning time
(measured with the collector off); with a young collection every 50,000 it took about a
third of that. Reference counting frees everything else as before, so memory does not
grow.
"""

from __future__ import annotations

import gc

# A young collection every this many net container allocations (Python's default: 700),
# the middle and old generations at this many of the younger's collections (10, 10).
YOUNG = 100_000
MIDDLE = 50
OLD = 100


def collect_rarely() -> None:
    """Move what the process has made so far (its modules, the machine's tables) out of
    the collector's way (``gc.freeze``) and collect young objects every ``YOUNG`` net
    container allocations instead of 700."""
    gc.freeze()
    gc.set_threshold(YOUNG, MIDDLE, OLD)
