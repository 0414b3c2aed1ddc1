"""The spec-built fixture table (rvlab.goals.fixture_table) against a real reset world's: the solver plans inside
drawers and lidded boxes from the former, the skill finds them where the latter says."""

from __future__ import annotations

import pytest

from rvlab.goals.observe import seeded_observation
from rvlab.sim.world import World


@pytest.mark.parametrize("seed", [None, 7])
def test_spec_table_matches_the_world(seed):
    with World("workshop", seed=seed) as world:
        real = world.observation()["articulated"]
    built = seeded_observation("workshop", seed)["articulated"]
    assert set(built) == set(real)
    for name, entry in real.items():
        mine = built[name]
        assert (mine["kind"], mine["joint"], mine["limits"]) == (entry["kind"], entry["joint"], entry["limits"])
        assert mine["joint_position"] == pytest.approx(entry["joint_position"], abs=1e-3)
        assert mine["open_fraction"] == pytest.approx(entry["open_fraction"], abs=0.02)
        assert mine["handle"] == pytest.approx(entry["handle"], abs=2e-3)
        assert mine["interior"]["center"] == pytest.approx(entry["interior"]["center"], abs=2e-3)
        assert mine["interior"]["size"] == pytest.approx(entry["interior"]["size"], abs=1e-6)
        assert mine["interior"]["yaw"] == pytest.approx(entry["interior"]["yaw"], abs=1e-6)


def test_scenes_without_fixtures_have_no_table():
    assert "articulated" not in seeded_observation("tabletop", 3)
