"""Store-time naming: a task-specific or clashing name is replaced by a generic one derived from the checks,
a description with coordinates by one derived from the checks and keywords; generic names are kept."""

from rvlab.agents import naming

OBJECTS = ["cube_red", "cube_green", "cube_blue", "cube_yellow", "box"]
COLOURS = ["red", "green", "blue", "yellow"]
SHAPES = {o: "box" for o in OBJECTS}


def decide(name, description="Set one cube on another.", *, kinds=("on_top", "unchanged"), moved=("cube_yellow",),
           params=("top_cube", "bottom_cube"), calls=("pick_and_place_cube",), existing=None, task_name="t"):
    return naming.decide_naming(name, description, params=list(params), calls=list(calls), check_kinds=list(kinds),
                                moved=list(moved), shapes=SHAPES, object_names=OBJECTS, colours=COLOURS,
                                task_name=task_name, existing_params=existing or {})


def test_a_generic_name_and_description_are_kept():
    d = decide("stack_cubes")
    assert (d.name, d.description, d.renamed, d.redescribed) == ("stack_cubes", "Set one cube on another.", "", False)


def test_a_name_that_mentions_colours_or_objects_is_derived_from_the_checks():
    assert decide("stack_yellow_on_blue").name == "stack_cube"
    d = decide("put_cube_green_and_cube_blue_in_box", kinds=("in_box", "in_box"), moved=("cube_green", "cube_blue"),
               params=("cube_names",))
    assert d.name == "put_cubes_in_box" and "mentions" in d.renamed


def test_a_task_label_or_the_task_name_with_digits_is_replaced():
    assert decide("task_3").name == "stack_cube"
    assert decide("place_cubes_2", kinds=("near_xy",), moved=("cube_red",), params=("cube_name", "target_xy")).name \
        == "place_cube"


def test_a_name_it_calls_or_taken_by_other_keywords_gets_a_distinguishing_word():
    assert decide("pick_and_place_cube").name == "stack_cube"
    taken = {"stack_cube": ["cube_name"], "stack_cubes": ["a", "b"]}
    d = decide("stack_cubes", kinds=("stack",), moved=("cube_red", "cube_green", "cube_blue"), params=("names",),
               existing=taken)
    assert d.name == "stack_cubes_three" and "other keywords" in d.renamed


def test_the_same_name_with_the_same_keywords_is_a_new_version_not_a_clash():
    d = decide("stack_cubes", existing={"stack_cubes": ["bottom_cube", "top_cube"]})
    assert d.name == "stack_cubes" and not d.renamed


def test_code_that_gave_no_name_is_always_named_by_what_it_does_never_a_version_of_another():
    # run() alone (the cut example's reply form): SKILL_METADATA was completed with the placeholder name
    box_params = ("cube_name", "target_xy", "target_z")
    placed = {naming.UNNAMED: list(box_params)}  # a placement stored before under the placeholder, same keywords
    d = decide(naming.UNNAMED, kinds=("in_box", "unchanged"), moved=("cube_red",), params=box_params, existing=placed)
    assert d.name == "put_cube_in_box" and d.renamed
    assert decide(naming.UNNAMED, kinds=("near_xy", "on_table"), moved=("cube_red",), params=box_params).name \
        == "place_cube"


def test_a_description_with_coordinates_or_object_names_is_derived():
    d = decide("stack_cubes", "Put cube_yellow on cube_blue at [0.450, 0.000].")
    assert d.redescribed and "[" not in d.description and "cube_yellow" not in d.description
    assert "top_cube, bottom_cube" in d.description


def test_complete_metadata_fills_what_is_missing_and_keeps_the_code():
    src = 'def run(robot, cube_name="cube_red"):\n    return True\n'
    out = naming.complete_metadata(src, "learned_skill", "Do it.")
    assert "SKILL_METADATA = " in out and out.endswith(src)
    bad = 'SKILL_METADATA = {"name": "Stack Cubes!", "description": ""}\n\ndef run(robot):\n    return True\n'
    out = naming.complete_metadata(bad, "learned_skill", "Do it.")
    meta = naming.ast.literal_eval(out.split("SKILL_METADATA = ", 1)[1].split("\n}\n")[0] + "}")
    assert meta == {"name": "stack_cubes", "description": "Do it.", "tags": ["skill"]}


def test_a_syntax_error_inside_skill_metadata_alone_is_repaired():
    broken = ('import math\n\nSKILL_METADATA = {"name": "pyramid_of_cubes", "description": "Checks: [{"check": '
              '"near_xy"}]", "tags": ["x"]}\n\ndef run(robot, cube="cube_red"):\n    return True\n')
    out = naming.complete_metadata(broken, "learned_skill", "Build it.")
    assert "def run(robot, cube=\"cube_red\"):\n    return True\n" in out and out.startswith("import math\n")
    meta = naming.ast.literal_eval(out.split("SKILL_METADATA = ", 1)[1].split("\n", 1)[0])
    assert meta == {"name": "pyramid_of_cubes", "description": "Build it.", "tags": ["skill"]}
    really_broken = broken.replace("    return True", "    return True)")
    assert naming.complete_metadata(really_broken, "learned_skill", "Build it.") == really_broken


def test_a_skill_that_moves_only_objects_too_wide_to_grasp_is_named_a_push():
    """The model's `push_block` names an object, so the name is derived; the block was pushed, not placed."""
    d = naming.decide_naming("push_block", "Push block to [0.42, 0.17].", params=["obj", "target_xy"], calls=[],
                             check_kinds=["near_xy", "unchanged"], moved=["block"], shapes={"block": "box"},
                             object_names=["block", *OBJECTS], colours=COLOURS, task_name="push_block",
                             existing_params={}, pushed=["block"])
    assert d.name == "push_object" and "mentions block" in d.renamed
    assert naming.derived_name(["near_xy"], ["block", "cube_red"], SHAPES, pushed=["block"]) == "place_cubes"
    assert naming.derived_name(["near_xy"], ["block"], {"block": "box"}) == "place_cube"  # not said to be pushed
