"""Terrain as data (frankctl/terrain.py) and where the plant's foot meets it (sim/terrain_contact.py)."""
import math

import numpy as np
import pytest

from frankctl.config.load import validate
from frankctl.userfiles import ConfigError
from frankctl.params import RobotParams
from frankctl.sim import plant as pl
from frankctl.sim.terrain_contact import gap_floor, segment_at
from frankctl.terrain import TerrainCfg, height, segments_array, stone_centres

L0 = 0.543


def test_stones_heights_as_a_fraction_of_L0():
    t = TerrainCfg(kind="stones", units="L0", stones=[[-1, 0.3, 0.0], [0.4, 0.46, 0.1]])
    seg = t.segments(L0)
    assert seg[1].tolist() == [0.4, 0.46, pytest.approx(0.0543), pytest.approx(0.0543)]
    assert height(seg, 0.43) == pytest.approx(0.0543)
    assert math.isnan(height(seg, 0.35))  # a gap


def test_profile_interpolates_linearly():
    seg = TerrainCfg(kind="profile", points=[[0, 0], [1, 0.1], [2, 0.0]]).segments(L0)
    assert height(seg, 0.5) == pytest.approx(0.05)
    assert height(seg, 1.5) == pytest.approx(0.05)
    assert math.isnan(height(seg, 2.5))


def test_a_riser_belongs_to_the_higher_tread():
    seg = TerrainCfg(kind="stairs", n=3, width_m=0.2, height=0.02, start_m=0.4).segments(L0)
    assert height(seg, 0.4) == pytest.approx(0.02)  # the shared x of platform and first tread
    assert height(seg, 0.85) == pytest.approx(0.06)
    assert height(seg, 50.0) == pytest.approx(0.06)  # the last tread goes on


def test_random_stones_are_seeded_and_keep_their_rules():
    t = TerrainCfg(kind="random_stones", n=50, width_m=0.06, gap_min_m=0.05, gap_max_m=0.2, height=0.05)
    a, b, c = t.segments(L0, seed=1), t.segments(L0, seed=1), t.segments(L0, seed=2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    stones = a[1:-1]
    gaps = a[1:, 0] - a[:-1, 1]
    assert np.all((gaps >= 0.05) & (gaps <= 0.2))
    assert np.allclose(stones[:, 1] - stones[:, 0], 0.06)
    assert np.abs(stones[:, 2]).max() <= 0.05 and np.abs(stones[:, 2]).max() > 0.04
    centres = stone_centres(a, 0.4)
    assert len(centres) == 50 and np.allclose(centres[:, 0], 0.5 * (stones[:, 0] + stones[:, 1]))


def test_lookup_on_the_flat_form():
    seg = np.array([[-1.0, 0.3, 0.0, 0.0], [0.4, 0.46, 0.05, 0.05], [0.6, 2.0, -0.02, -0.02]])
    tr = np.concatenate(([9.0, 9.0], segments_array(seg)))  # at an offset, as in the plant's sg
    assert segment_at(tr, 2, 0.3) == 0 and segment_at(tr, 2, 0.35) == -1 and segment_at(tr, 2, 0.45) == 1
    assert gap_floor(tr, 2, 0.5) == pytest.approx(-0.02)  # the lower edge: a foot below it lands nowhere
    assert gap_floor(tr, 2, 3.0) == pytest.approx(-0.02)


@pytest.mark.parametrize("terrain, key", [
    ({"kind": "stones"}, "terrain.stones"),
    ({"kind": "stones", "stones": [[0, 0.5, 0], [0.4, 0.6, 0]]}, "terrain.stones.1"),
    ({"kind": "stones", "stones": [[0.5, 0.4, 0]]}, "terrain.stones.0"),
    ({"kind": "profile", "points": [[0, 0], [0, 1]]}, "terrain.points.1"),
    ({"kind": "random_stones", "gap_min_m": 0.2, "gap_max_m": 0.1}, "terrain.gap_max_m"),
    ({"kind": "stairs", "height": 0.1, "n": 20}, "terrain.height"),
    ({"kind": "rocks"}, "terrain.kind"),
    ({"kind": "stones", "stones": [[0, 1, 0]], "colour": 1}, "terrain.colour"),
])
def test_bad_terrain_is_one_line_naming_the_key(terrain, key):
    data = {"kind": "step_length", "robot": {}, "commands": {"step_length": [0.2]}, "terrain": terrain}
    with pytest.raises(ConfigError) as exc:
        validate(data)
    assert len(exc.value.problems) == 1 and exc.value.problems[0].startswith(key), exc.value.problems


def test_terrain_and_random_ground_do_not_mix():
    data = {"kind": "step_length", "robot": {}, "commands": {"step_length": [0.2]},
            "terrain": {"kind": "stairs"}, "ground": {"kind": "random", "std": 0.01}}
    with pytest.raises(ConfigError, match="ground.kind"):
        validate(data)


# --------------------------------------------------------------------------- the plant's foot

def _drop(seg, x_hip, y_hip, xd, theta=0.0, ticks=600):
    """Let the plant fall from a flight state over the terrain; (phase, foot y, fall code)."""
    p = RobotParams().to_array()
    sg = np.zeros(pl.SG_LEN)
    sg[pl.SG_DT], sg[pl.SG_SUBSTEPS], sg[pl.SG_Y_MIN], sg[pl.SG_TH_MAX] = 1e-3, 2, -10.0, 1.5
    sg[pl.SG_STANCE_MAX], sg[pl.SG_FLIGHT_MAX], sg[pl.SG_GROUND_MU] = 1.0, 3.0, 0.8
    sg = np.concatenate((sg, segments_array(seg)))
    ps = np.zeros(pl.PS_LEN)
    ps[pl.PS_XF:pl.PS_XF + 8] = [x_hip, y_hip, theta, 0.02, xd, 0.0, 0.0, 0.0]
    hs = np.zeros(pl.HS_LEN)
    for _ in range(ticks):
        pl.integrate_tick(ps, 0.0, 0.0, sg, p, hs)
        if int(ps[pl.PS_PHASE]) == 1 or hs[pl.HS_FALL]:
            break
    return int(ps[pl.PS_PHASE]), ps[pl.PS_FOOTY], int(hs[pl.HS_FALL]), hs[pl.HS_FOOT_X]


STONES = np.array([[-1.0, 0.3, 0.0, 0.0], [0.40, 0.46, 0.05, 0.05], [0.60, 2.0, -0.02, -0.02]])


def test_foot_lands_on_the_stone_at_its_height():
    phase, foot_y, fall, foot_x = _drop(STONES, 0.43, 0.65, 0.0)
    assert (phase, fall) == (1, 0) and foot_y == pytest.approx(0.05) and foot_x == pytest.approx(0.43)


def test_foot_in_a_gap_falls_and_says_where():
    phase, _, fall, foot_x = _drop(STONES, 0.35, 0.65, 0.0)
    assert phase == 0 and fall == pl.FALL_GAP and foot_x == pytest.approx(0.35, abs=1e-3)


def test_foot_that_meets_a_stone_below_its_top_strikes_its_side():
    # the foot drops into the gap in front of the stone, below its top, moving towards it
    phase, _, fall, foot_x = _drop(STONES, 0.36, 0.575, 1.0)
    assert phase == 0 and fall == pl.FALL_EDGE and foot_x == pytest.approx(0.40)


def test_foot_that_clears_the_edge_lands_on_top():
    phase, foot_y, fall, foot_x = _drop(STONES, 0.395, 0.60, 0.3)
    assert (phase, fall) == (1, 0) and foot_y == pytest.approx(0.05) and 0.40 <= foot_x <= 0.46


def test_hip_height_counts_from_the_last_foothold_on_a_terrain():
    # sim.y_min = 0.3 m: a hip 0.45 m above a foothold 0.2 m down stairs is no fall on a terrain
    sg = np.zeros(pl.SG_LEN)
    sg[pl.SG_Y_MIN], sg[pl.SG_TH_MAX], sg[pl.SG_STANCE_MAX], sg[pl.SG_FLIGHT_MAX] = 0.3, 1.5, 1.0, 3.0
    ps = np.zeros(pl.PS_LEN)
    ps[pl.PS_FOOTY] = -0.2
    assert pl.fall_check_at(ps, sg, 0.0, 0.25) == pl.FALL_HIP_LOW  # flat ground: from y = 0
    terrain = np.concatenate((sg, segments_array(STONES)))
    assert pl.fall_check_at(ps, terrain, 0.0, 0.25) == pl.FALL_NONE
    assert pl.fall_check_at(ps, terrain, 0.0, 0.05) == pl.FALL_HIP_LOW


def test_terrain_is_the_frankctl_plant_s_only():
    data = {"kind": "step_length", "robot": {}, "commands": {"step_length": [0.2]},
            "terrain": {"kind": "stairs"}, "plant": {"engine": "mujoco"}}
    with pytest.raises(ConfigError, match="plant.engine"):
        validate(data)


def test_a_foothold_run_needs_a_terrain():
    with pytest.raises(ConfigError, match="^terrain"):
        validate({"kind": "foothold", "robot": {}, "commands": {}})


def test_terrain_from_a_file_next_to_the_config(tmp_path):
    from frankctl.config.load import load_experiment

    (tmp_path / "course.yaml").write_text("kind: stones\nstones: [[-5, 0.3, 0.0], [0.4, 0.46, 0.02]]\n")
    cfg_file = tmp_path / "run.yaml"
    cfg_file.write_text("kind: foothold\nrobot: {}\ncommands: {}\nterrain: course.yaml\n")
    cfg, _ = load_experiment(cfg_file)
    # the release, then the one stone: the 5.3 m platform is longer than a stone (1 m)
    assert cfg.terrain.stones[1] == (0.4, 0.46, 0.02) and cfg.n_hops == 2
    (tmp_path / "course.yaml").write_text("kind: stones\nstones: [[0.5, 0.4, 0.0]]\n")
    with pytest.raises(ConfigError, match=r"^terrain\.stones\.0 = "):
        load_experiment(cfg_file)
    with pytest.raises(ConfigError, match="terrain file not found"):
        load_experiment(cfg_file, ["terrain=missing.yaml"])
