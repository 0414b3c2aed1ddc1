"""Drawers of generated sizes, travels, handles and places: each one built from scene data opens when its handle
is pulled and closes when pushed (real physics, robot API calls only), so the builder is not tuned to the
workshop's one drawer."""

from pathlib import Path

from hypothesis import HealthCheck, given, settings, strategies as st

from rvlab.sim import reference_motions as rm
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.scene import parse_scene
from rvlab.sim.world import World

SCENE = """
[scene]
name = "generated_drawer"
[[objects]]
name = "cube_a"
shape = "box"
size = [0.05, 0.05, 0.05]
position = [0.34, {cube_y}]
[[drawers]]
name = "drawer"
position = [{x}, {y}]
size = [{sx}, {sy}, {sz}]
limits = [0.0, {travel}]
handle_position = [-0.025, {hy}, {hz}]
friction = {friction}
"""


@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(sx=st.floats(0.14, 0.2), sy=st.floats(0.14, 0.22), sz=st.floats(0.08, 0.11), travel=st.floats(0.06, 0.1),
       y=st.floats(-0.2, 0.2), x=st.floats(0.58, 0.64), friction=st.floats(0.5, 4.0), handle=st.floats(-0.5, 0.5))
def test_a_generated_drawer_opens_by_its_handle_and_closes(sx, sy, sz, travel, y, x, friction, handle):
    hy = round(handle * (sy / 2 - 0.04), 4)
    hz = round(sz / 2 - 0.035, 4)  # the handle 3.5 cm below the cabinet's top: room for the fingers above it
    text = SCENE.format(cube_y=-0.3 if y > 0 else 0.3, x=round(x, 4), y=round(y, 4), sx=round(sx, 4),
                        sy=round(sy, 4), sz=round(sz, 4), travel=round(travel, 4), hy=hy, hz=hz,
                        friction=round(friction, 3))
    spec = parse_scene(text, Path("generated.toml"))
    with World(spec) as world:
        api = RobotAPI(world)
        opened = rm.open_drawer(api, "drawer")
        assert opened.open_fraction > 0.8, (text, api.logs)
        closed = rm.close_drawer(api, "drawer")
        assert closed.open_fraction < 0.05, (text, api.logs)
