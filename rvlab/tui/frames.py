"""The world's pictures in the lab: starting the frame renderer, feeding it the loop's observations and showing
what it draws (`FrameFeed`, mixed into LabApp).

Separate from app.py because frames are their own traffic with their own thread: the loop's thread hands over
observations (`_on_frame`), `render.FrameRenderer` turns them into Strips, and only the newest reaches the
world view. The state it uses (`renderer`, `current_observation`, `use_renderer`) is set in LabApp.__init__.
"""

from __future__ import annotations

from typing import Any

from rvlab.tui.messages import FrameRendered
from rvlab.tui.widgets.world_view import WorldView


class FrameFeed:
    """LabApp's frame handling (a mixin: `self` is the LabApp)."""

    def _start_renderer(self) -> None:
        from rvlab.tui.render import FrameRenderer

        settings = self.settings

        def make() -> Any:
            from rvlab.sim.camera import SceneRenderer
            from rvlab.sim.scene import load_scene
            from rvlab.tui.render import scene_observation

            spec = load_scene(settings.sim.scene, settings.sim.seed)
            renderer = SceneRenderer(spec)
            if self.current_observation is None:
                self.renderer.submit(scene_observation(spec))
            return renderer

        self.renderer = FrameRenderer(make, lambda obs, strips: self.post_message(FrameRendered(obs, strips)))
        world = self.lab.query_one(WorldView)
        self.renderer.set_size(world.size.width, world.size.height)
        self.renderer.start()

    def _on_frame(self, observation: dict[str, Any]) -> None:  # the loop's thread
        renderer = self.renderer
        if renderer is not None:
            renderer.submit(observation)
        else:
            self.post_message(FrameRendered(observation, None))

    @property
    def observation_for_person(self) -> dict[str, Any]:
        """The world as the lab last saw it, else the scene's initial layout (to check a typed task against)."""
        if self.current_observation is not None:
            return self.current_observation
        try:
            from rvlab.sim.scene import load_scene
            from rvlab.tui.render import scene_observation

            return scene_observation(load_scene(self.settings.sim.scene, self.settings.sim.seed))
        except Exception:
            return {}

    def show_observation(self, observation: dict[str, Any]) -> None:
        """Show a state the lab learnt from an event rather than a frame (e.g. the world restored)."""
        self._on_frame(observation)

    def on_frame_rendered(self, message: FrameRendered) -> None:
        if self._installed_screen("lab") is None:
            return
        self.current_observation = message.observation
        if message.strips is None and self.renderer is not None and self.renderer.error:
            self.lab.world.set_placeholder(f"no camera image ({self.renderer.error}); positions on the right")
        self.lab.handle_frame(message.observation, message.strips)

    def on_world_view_resized(self, message: WorldView.Resized) -> None:
        if self.renderer is not None:
            self.renderer.set_size(message.width, message.rows)
