"""The table layout's names for the agents' modules: the geometry itself is rvlab.goals.table (the goal model,
where the solver places free coordinates with it); this module only re-exports it for the curriculum, its last
importer (the ladder, the structures and the decomposition import rvlab.goals.table)."""

from __future__ import annotations

from rvlab.goals.table import (BOX_WALL, FINGER_CLEARANCE, TABLE_Z, WORKSPACE_X, WORKSPACE_Y, find_layout,
                               free_spot_near, free_spots, has_something_on_top, object_height)

__all__ = ["WORKSPACE_X", "WORKSPACE_Y", "TABLE_Z", "FINGER_CLEARANCE", "BOX_WALL", "find_layout", "free_spot_near",
           "free_spots", "has_something_on_top", "object_height"]
