"""The run directory's writer moved to `rvlab.loop.recorder` (the loop writes the record, this package reads it
back, and the loop must not import this package). This name is kept for importers of the old place."""

from rvlab.loop.recorder import *  # noqa: F401,F403
from rvlab.loop.recorder import read_jsonl  # noqa: F401 (the name the old importers use)
