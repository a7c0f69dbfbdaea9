"""Bad input gets a clear error naming the field and its allowed range."""
import numpy as np
import pytest

from screw_vehicle_sim.config import validate
from screw_vehicle_sim.dem.bed import BedParams
from screw_vehicle_sim.dem.params import DemParams, MaterialsParams
from screw_vehicle_sim.dem.particles import make_particles, sphere_template
from screw_vehicle_sim.dem.simulation import DemSimulation
from screw_vehicle_sim.errors import ConfigError, TimestepError

from .helpers import GLASS, params, spheres, table


def _materials(**interaction):
    inter = dict(pair=["glass", "glass"], restitution=0.5, static_friction=0.3, rolling_friction=0.0)
    inter.update(interaction)
    return dict(materials={"glass": GLASS}, interactions=[inter])


def test_negative_radius():
    with pytest.raises(ValueError, match=r"particles.diameter_m must be > 0"):
        make_particles(sphere_template(), np.array([2e-3, -1e-3]), 2500.0, np.zeros((2, 3)))
    with pytest.raises(ConfigError, match=r"bed.particles.mean_diameter_m: Input should be greater than 0"):
        validate(BedParams, dict(length_m=0.1, width_m=0.1, depth_m=0.1, particles=dict(mean_diameter_m=-2e-3)),
                 root="bed")


@pytest.mark.parametrize("value, bound", [(2.5, "less than or equal to 2"), (-0.1, "greater than or equal to 0")])
def test_friction_out_of_range(value, bound):
    with pytest.raises(ConfigError, match=rf"materials.interactions.0.static_friction: Input should be {bound}"):
        validate(MaterialsParams, _materials(static_friction=value), root="materials")


def test_restitution_and_unknown_key_and_unknown_material():
    with pytest.raises(ConfigError, match=r"interactions.0.restitution: Input should be greater than 0"):
        validate(MaterialsParams, _materials(restitution=0.0))
    with pytest.raises(ConfigError, match=r"interactions.0.static_fricton: Extra inputs are not permitted"):
        validate(MaterialsParams, _materials(static_fricton=0.3))
    with pytest.raises(ConfigError, match=r"unknown material 'steel'"):
        validate(MaterialsParams, _materials(pair=["glass", "steel"]))


def test_unstable_timestep_names_both_numbers():
    p = spheres([[0, 0, 0]])
    with pytest.raises(TimestepError) as err:
        DemSimulation(p, table(), params(dt=2e-5))
    msg = str(err.value)
    assert "dem.timestep_s = 2e-05 s exceeds the stable limit 1.291e-05 s" in msg
    assert "Rayleigh time 3.229e-05 s" in msg


def test_default_timestep_is_the_rayleigh_fraction():
    sim = DemSimulation(spheres([[0, 0, 0]]), table(), params())
    assert sim.dt == pytest.approx(0.15 * 3.229e-5, rel=1e-3)


def test_missing_interaction_for_a_pair_that_can_touch():
    from screw_vehicle_sim.dem.params import material_table
    from screw_vehicle_sim.dem.simulation import Plane

    t = material_table(validate(MaterialsParams, dict(materials={"glass": GLASS, "abs": GLASS}, interactions=[
        dict(pair=["glass", "glass"], restitution=0.5, static_friction=0.3, rolling_friction=0.0)])))
    with pytest.raises(ConfigError, match=r"no entry for pair \[glass, abs\]"):
        DemSimulation(spheres([[0, 0, 0]]), t, DemParams(), planes=[Plane((0, 0, -1), (0, 0, 1), 1)])


def test_run_config_errors_name_the_field_and_range():
    from screw_vehicle_sim.sim.runs import load_run_config

    with pytest.raises(ConfigError, match=r"run_coarse.run.rpm: Input should be less than or equal to 200"):
        load_run_config("run_coarse", {"run": {"rpm": 300}})
    with pytest.raises(ConfigError, match=r"run.gravity.*\(0, 100\] m/s\^2"):
        load_run_config("run_coarse", {"run": {"gravity": -1.62}})
    with pytest.raises(ConfigError, match=r"run.gravity"):
        load_run_config("run_coarse", {"run": {"gravity": "mars"}})
    with pytest.raises(ConfigError, match=r"run.command_period_s"):  # the firmware stops motors after 2 s
        load_run_config("run_coarse", {"run": {"command_period_s": 2.5}})


def test_a_bed_too_small_for_the_craft_is_refused_naming_the_bed_size():
    from screw_vehicle_sim.config import load
    from screw_vehicle_sim.craft.assembly import CraftParams, build_craft
    from screw_vehicle_sim.dem.bed import SettledBed
    from screw_vehicle_sim.dem.params import material_table
    from screw_vehicle_sim.sim.craft_sim import place_craft

    model = build_craft(CraftParams(), material_table(load(MaterialsParams, "materials")))
    bed = SettledBed(spheres([[0.015, 0.015, 0.001]]), np.zeros(3), np.array([0.03, 0.03, 0.002]), None, None)
    with pytest.raises(ConfigError, match=r"make bed.length_m/width_m larger"):
        place_craft(model, bed, rear_clearance_m=0.01, drop_gap_m=5e-4)


def test_the_craft_is_set_on_the_highest_grain_and_the_levelled_surface_is_the_columns_median():
    """A flat layer of 8 mm grains with one grain resting on it under the craft: the craft is
    set on that grain (its top 8 mm above the layer's), the levelled surface is the layer's."""
    from screw_vehicle_sim.config import load
    from screw_vehicle_sim.craft.assembly import CraftParams, build_craft
    from screw_vehicle_sim.dem.bed import SettledBed
    from screw_vehicle_sim.dem.params import material_table
    from screw_vehicle_sim.sim.craft_sim import place_craft, surface_under_craft

    model = build_craft(CraftParams(), material_table(load(MaterialsParams, "materials")))
    d = 0.008
    xs, ys = np.meshgrid(np.arange(d / 2, 0.24, d), np.arange(d / 2, 0.20, d))
    layer = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, d / 2)])
    state, (lo, hi) = place_craft(model, SettledBed(spheres(layer, d), np.zeros(3), np.array([0.24, 0.20, 0.05]),
                                                    None, None), 0.01, 0.0)
    on_top = [[state.x[0] + 0.3 * hi[0], state.x[1], 1.5 * d]]
    bed = SettledBed(spheres(np.vstack([layer, on_top]), d), np.zeros(3), np.array([0.24, 0.20, 0.05]), None, None)
    highest, levelled = surface_under_craft(model, bed, 0.01)
    assert highest == pytest.approx(2 * d) and levelled == pytest.approx(d)
    placed, _ = place_craft(model, bed, 0.01, 0.0)
    assert placed.x[2] + model.lowest_point_m == pytest.approx(highest)


def test_a_run_configuration_lays_its_materials_block_over_its_materials_file():
    """run_dem_small: the paper's materials with glass 100x softer, everything else the file's;
    an interaction override is matched by its pair in either order; one without a pair is refused."""
    from screw_vehicle_sim.dem.params import merge_materials
    from screw_vehicle_sim.sim.runs import load_run_config

    paper, small = load_run_config("run_coarse").materials, load_run_config("run_dem_small").materials
    assert small.materials["glass"].youngs_modulus_pa == 7.0e5 and paper.materials["glass"].youngs_modulus_pa == 7.0e7
    assert small.materials["abs"] == paper.materials["abs"] and small.interactions == paper.interactions
    base = paper.model_dump()
    merged = merge_materials(base, {"interactions": [{"pair": ["abs", "glass"], "static_friction": 0.3}]})
    changed = [i for i in merged["interactions"] if sorted(i["pair"]) == ["abs", "glass"]]
    assert len(changed) == 1 and changed[0]["static_friction"] == 0.3
    assert changed[0]["rolling_friction"] == next(i.rolling_friction for i in paper.interactions
                                                  if sorted(i.pair) == ["abs", "glass"])
    assert len(merged["interactions"]) == len(base["interactions"])
    with pytest.raises(ConfigError, match=r"materials.interactions\[0\]"):
        merge_materials(base, {"interactions": [{"static_friction": 0.3}]})



def test_a_copy_with_other_figures_derives_its_own_constants():
    """``model_copy(update=...)`` of a parameters model does not keep what was cached from the
    old figures (a copy with another gear ratio once kept the original's motor constants, so
    its screw turned at the original's speed)."""
    from screw_vehicle_sim.drive.motor import GearmotorParams

    original = GearmotorParams()
    assert original.constants.gear_ratio == 50.0  # cached on the original
    copy = original.model_copy(update={"gear_ratio": 100.0})
    assert copy.constants.gear_ratio == 100.0
    assert copy.constants.k_e_v_s_rad == pytest.approx(original.constants.k_e_v_s_rad / 2.0)
    assert original.model_copy().constants is original.constants  # a plain copy may share them


@pytest.mark.parametrize("argv, flag, allowed", [
    (["run", "--duration", "0"], "--duration (run.duration_s)", "allowed (0, 600]"),
    (["run", "--rpm", "1e6"], "--rpm (run.rpm)", "allowed [-200, 200]"),
    (["run", "--rpm", "nan"], "--rpm (run.rpm)", "allowed [-200, 200]"),
    (["run", "--gravity", "mars"], "--gravity (run.gravity)", "(0, 100] m/s^2"),
    (["run", "--gravity", "-1.62"], "--gravity (run.gravity)", "(0, 100] m/s^2"),
    (["demo", "--duration", "0"], "--duration (run.duration_s)", "allowed (0, 600]"),  # not "until SIGINT"
    (["demo", "--duration", "nan"], "--duration (run.duration_s)", "allowed (0, 600]"),
    (["demo", "--gravity", "mars"], "--gravity (run.gravity)", "(0, 100] m/s^2"),
    (["demo", "--profile", "0:x"], "--profile '0:x'", "START_S:RPM"),
    (["analyze", "x.mcap", "--counts-per-rev", "-1"], "--counts-per-rev", "positive finite"),
    (["analyze", "x.mcap", "--pitch-m", "nan"], "--pitch-m", "positive finite"),
    (["analyze", "x.mcap", "--workers", "0"], "--workers", "1 or more"),
])
def test_a_bad_command_line_override_is_one_line_naming_the_flag_and_range(argv, flag, allowed, capsys, tmp_path):
    """As a bad value in a YAML file is: one line, the flag, its field and the allowed range,
    exit status 2, before anything runs."""
    from screw_vehicle_sim.cli import main

    assert main(["-q", *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {flag}") and allowed in err, err
    assert not (tmp_path / "out").exists()  # nothing was started


@pytest.mark.parametrize("content", [b"", b"hello, this is not a recording\n"])
def test_recover_mcap_on_a_file_that_is_no_mcap_says_so_and_writes_nothing(content, capsys, tmp_path):
    from screw_vehicle_sim.cli import main

    src, out = tmp_path / "bad.mcap", tmp_path / "out.mcap"
    src.write_bytes(content)
    assert main(["recover-mcap", str(src), str(out)]) == 2
    err = capsys.readouterr().err
    assert "nothing was recoverable" in err and ("empty" in err if not content else "not an MCAP file" in err)
    assert not out.exists()
