"""`rvlab scene list|show`: what worlds exist and what is in them (no physics needed)."""

from __future__ import annotations

import argparse
import json

from rvlab.config import Settings
from rvlab.sim.scene import SceneError, list_scenes, load_scene
from rvlab.textsafe import terminal_text


def cmd_scene_list(args: argparse.Namespace, settings: Settings) -> int:
    from rvlab.usage import UsageError

    try:
        scenes = list_scenes()
    except SceneError as exc:
        raise UsageError(str(exc)) from None
    if getattr(args, "json", False):
        print(json.dumps([{"name": s.name, "description": s.description, "objects": s.object_names,
                           "box": s.box is not None, "path": str(s.path)} for s in scenes]))
        return 0
    width = max(len(s.name) for s in scenes)
    for s in scenes:
        marker = "*" if s.name == settings.sim.scene else " "
        print(terminal_text(f"{marker} {s.name:{width}}  {len(s.objects)} objects{' + box' if s.box else '':7}  "
                            f"{s.description}"))  # a scene file's text, shown with escapes
    return 0


def cmd_scene_show(args: argparse.Namespace, settings: Settings) -> int:
    from rvlab.usage import UsageError

    name = args.name or settings.sim.scene
    try:
        spec = load_scene(name, args.seed)
    except SceneError as exc:
        raise UsageError(str(exc)) from None
    data = spec.to_dict()
    if args.json:
        print(json.dumps(data))
        return 0
    layout = "fixed layout" if spec.seed is None else f"seed {spec.seed}"
    print(terminal_text(f"scene {spec.name} ({layout}): {spec.description}"))
    print(f"{'name':14} {'shape':9} {'size (m)':20} {'x':>7} {'y':>7} {'z':>7} {'yaw':>7}  color")
    for obj in data["objects"]:
        x, y, z = obj["position"]
        size = "x".join(f"{v:g}" for v in obj["size"])
        print(f"{obj['name']:14} {obj['shape']:9} {size:20} {x:7.3f} {y:7.3f} {z:7.3f} {obj['yaw']:7.3f}  {obj['color']}")
    if data["box"]:
        box = data["box"]
        x, y, z = box["position"]
        inner = "x".join(f"{v:g}" for v in box["inner_size"])
        print(f"{box['name']:14} {'open box':9} {inner + ' inner':20} {x:7.3f} {y:7.3f} {z:7.3f} {0:7.3f}  "
              f"walls {box['wall_height']:g} m")
    fixtures = data.get("fixtures", [])
    if fixtures:
        print(f"{'joints':14} {'kind':9} {'joint':20} {'x':>7} {'y':>7} {'':>7} {'yaw':>7}  type, limits")
    for f in fixtures:
        j = f["joint"]
        low, high = j["limits"]
        print(f"{f['name']:14} {f['kind']:9} {j['name']:20} {f['position'][0]:7.3f} {f['position'][1]:7.3f} "
              f"{'':7} {f['yaw']:7.3f}  {j['type']}, {low:g} .. {high:g} {j['unit']}")
    return 0
