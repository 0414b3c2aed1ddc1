"""The goal model: predicates as registered classes with declared constraints, their geometry, the table layout,
and the solver that turns a goal into per-object targets and ordered moves. Below rvlab.agents (which may import
it); it imports nothing above rvlab.sim."""

from rvlab.goals import predicates_relational as _relational  # noqa: F401  registers the relational predicates
from rvlab.goals import predicates_articulated as _articulated  # noqa: F401  registers joint, inside and yaw predicates
from rvlab.goals import predicates_start_places as _start_places  # noqa: F401  registers swap, in_place_of, towards

