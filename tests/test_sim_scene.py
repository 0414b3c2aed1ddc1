"""Scene files: validation errors name the file and field; seeded layouts are reproducible and clear."""

import math
from pathlib import Path

import pytest

from rvlab.sim.scene import SceneError, list_scenes, load_scene, parse_scene

GOOD = """
[scene]
name = "t"
[[objects]]
name = "cube_a"
shape = "box"
size = [0.05, 0.05, 0.05]
position = [0.45, 0.0]
"""


def test_default_scene_has_four_cubes_and_a_box_in_the_workspace():
    spec = load_scene("tabletop")
    assert spec.object_names == ["cube_red", "cube_green", "cube_blue", "cube_yellow"]
    assert spec.box is not None and spec.box.name == "box"
    for obj in spec.objects:
        assert 0.3 <= obj.position[0] <= 0.7 and -0.4 <= obj.position[1] <= 0.4
        assert obj.size == (0.05, 0.05, 0.05)


def test_more_than_one_scene_and_not_always_four_cubes():
    scenes = {s.name: s for s in list_scenes()}
    assert {"tabletop", "six_cubes", "cubes_and_cylinders"} <= set(scenes)
    assert len(scenes["six_cubes"].objects) == 6
    assert any(o.shape == "cylinder" for o in scenes["cubes_and_cylinders"].objects)


def test_bad_toml_names_the_file(tmp_path: Path):
    path = tmp_path / "broken.toml"
    path.write_text("[scene\nname = 1")
    with pytest.raises(SceneError, match="broken.toml: not valid TOML"):
        load_scene(path)


def test_unknown_shape_names_field_and_allowed_values():
    with pytest.raises(SceneError, match=r"x\.toml: objects\[0\]\.shape: 'sphere' is not one of box, cylinder"):
        parse_scene(GOOD.replace('"box"', '"sphere"'), Path("x.toml"))


def test_missing_field_and_bad_type():
    with pytest.raises(SceneError, match=r"objects\[0\]\.position: missing"):
        parse_scene(GOOD.replace("position = [0.45, 0.0]", ""), Path("x.toml"))
    with pytest.raises(SceneError, match=r"objects\[0\]\.size: expected a list of 3 numbers"):
        parse_scene(GOOD.replace("[0.05, 0.05, 0.05]", '"big"'), Path("x.toml"))
    with pytest.raises(SceneError, match=r"objects\[0\]\.colour: unknown field"):
        parse_scene(GOOD + 'colour = "red"\n', Path("x.toml"))


def test_overlapping_objects_are_rejected():
    text = GOOD + GOOD.split("[scene]\nname = \"t\"")[1].replace("cube_a", "cube_b").replace("0.45, 0.0", "0.47, 0.01")
    with pytest.raises(SceneError, match=r"x\.toml: cube_b\.position: overlaps cube_a"):
        parse_scene(text, Path("x.toml"))


def test_outside_workspace_and_duplicate_names():
    with pytest.raises(SceneError, match="outside the workspace"):
        parse_scene(GOOD.replace("0.45, 0.0", "0.9, 0.0"), Path("x.toml"))
    text = GOOD + GOOD.split("[scene]\nname = \"t\"")[1].replace("0.45, 0.0", "0.6, 0.2")
    with pytest.raises(SceneError, match="duplicate names: cube_a"):
        parse_scene(text, Path("x.toml"))


def test_unknown_scene_lists_known_ones():
    with pytest.raises(SceneError, match="unknown scene 'nope'; scenes are: .*tabletop"):
        load_scene("nope")


def test_seeded_layout_is_reproducible_and_keeps_clearance():
    a, b, c = load_scene("tabletop", 7), load_scene("tabletop", 7), load_scene("tabletop", 8)
    assert a.to_dict() == b.to_dict()
    assert a.to_dict() != c.to_dict()
    fixed = load_scene("tabletop")
    assert fixed.seed is None and a.seed == 7
    for seed in range(20):
        spec = load_scene("six_cubes", seed)
        objs = spec.objects
        for i, o in enumerate(objs):
            for p in objs[:i]:
                gap = math.dist(o.position, p.position) - o.footprint_radius - p.footprint_radius
                assert gap >= spec.layout.min_clearance - 1e-9


def test_a_deeply_nested_scene_file_is_a_scene_error(tmp_path: Path):
    path = tmp_path / "deep.toml"
    path.write_text("objects = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(SceneError, match="deep.toml: nested more than"):
        load_scene(path)


def test_a_huge_scene_file_is_refused_by_its_size_before_it_is_read(tmp_path: Path):
    import tracemalloc

    from rvlab.sim.scene import MAX_SCENE_FILE_BYTES

    huge = tmp_path / "huge.toml"
    with huge.open("wb") as fh:  # sparse: a gigabyte on paper, nothing on disk
        fh.truncate(1 << 30)
    tracemalloc.start()
    with pytest.raises(SceneError) as info:
        load_scene(huge)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert str(huge) in str(info.value) and f"{MAX_SCENE_FILE_BYTES:,}" in str(info.value)
    assert peak < 2 * MAX_SCENE_FILE_BYTES
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"name = \"x\"\n\xff\xfe")
    with pytest.raises(SceneError, match="not UTF-8"):
        load_scene(binary)
