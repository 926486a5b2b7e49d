"""Courts: every location and context builds, and differs where it should; appearance is random but seeded."""

import itertools

import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.sim.arena import build_world, randomize_appearance
from wildwalk.sim.locations import CONTEXTS, LOCATIONS, get_context, get_location

TIMESTEP = 0.005


@pytest.fixture(scope="module")
def worlds():
    return {(loc, ctx): build_world(get_location(loc), get_context(ctx), None, TIMESTEP)
            for loc, ctx in itertools.product(LOCATIONS, CONTEXTS)}


def _textures(world):
    m = world.model
    out = []
    for tex in (world.floor_tex, world.wall_tex):
        adr, n = m.tex_adr[tex], m.tex_height[tex] * m.tex_width[tex] * m.tex_nchannel[tex]
        out.append(m.tex_data[adr : adr + n].copy())
    return out


def test_every_location_and_context_builds(worlds):
    assert len(LOCATIONS) >= 4 and {"lab", "home"} <= set(LOCATIONS)
    assert set(CONTEXTS) == {"nominal", "extra-wall", "black-floor", "robot3", "loose-knee", "open"}
    for (loc, ctx), world in worlds.items():
        assert world.model.nu == 20
        sx, sy = LOCATIONS[loc].court_size
        away = 2 * CONTEXTS[ctx].walls_away  # the open floor's walls are farther out, the others' on the court
        assert (2 * world.layout.half_x, 2 * world.layout.half_y) == (sx + away, sy + away)
        assert len(world.wall_geoms) == (5 if ctx == "extra-wall" else 4)


def test_locations_differ_in_size_appearance_and_light():
    sizes = {loc.court_size for loc in LOCATIONS.values()}
    lights = {(loc.light_rgb, loc.light_intensity) for loc in LOCATIONS.values()}
    rooms = {loc.room_rgb for loc in LOCATIONS.values()}
    assert len(sizes) >= 4 and len(lights) == len(LOCATIONS) and len(rooms) == len(LOCATIONS)
    assert LOCATIONS["lab"].court_size == (4.0, 4.0)


def test_court_size_override():
    world = build_world(get_location("lab"), get_context("nominal"), (2.5, 6.0), TIMESTEP)
    assert (world.layout.half_x, world.layout.half_y) == (1.25, 3.0)


def test_robot3_is_a_worn_robot_and_nominal_is_the_model(worlds):
    nominal, worn = worlds[("lab", "nominal")].model, worlds[("lab", "robot3")].model
    assert np.all(worlds[("lab", "nominal")].joint_offsets == 0)
    offsets = worlds[("lab", "robot3")].joint_offsets
    assert np.all(offsets != 0) and np.abs(offsets).max() <= 0.05 + 1e-12  # a few degrees at most
    for field in ("dof_frictionloss", "dof_damping"):
        ratio = getattr(worn, field)[6:] / getattr(nominal, field)[6:]
        assert np.all((ratio > 1.05) & (ratio < 2.5)), field
    kp_ratio = worn.actuator_gainprm[:, 0] / nominal.actuator_gainprm[:, 0]
    assert np.all((kp_ratio > 0.8) & (kp_ratio < 1.0))
    np.testing.assert_allclose(worn.actuator_biasprm[:, 1], -worn.actuator_gainprm[:, 0])


def test_textures_differ_between_episodes_and_repeat_with_a_seed(worlds):
    world = worlds[("lab", "nominal")]
    rng = np.random.default_rng(123)
    draws = []
    for _ in range(6):
        info = randomize_appearance(world, rng)
        draws.append((_textures(world), info))
    for (a, _), (b, _) in itertools.combinations(draws, 2):
        assert not np.array_equal(a[0], b[0]) and not np.array_equal(a[1], b[1])
    patterns = {info["floor_pattern"] for _, info in draws} | {info["wall_pattern"] for _, info in draws}
    assert len(patterns) >= 3  # many patterns, not one
    rng = np.random.default_rng(123)
    info = randomize_appearance(world, rng)
    np.testing.assert_array_equal(_textures(world)[0], draws[0][0][0])
    assert info == draws[0][1]


def test_black_floor_is_black(worlds):
    world = worlds[("home", "black-floor")]
    for seed in range(3):
        randomize_appearance(world, np.random.default_rng(seed))
        floor, wall = _textures(world)
        assert floor.max() < 12 and wall.mean() > 12


def test_extra_wall_inside_court(worlds):
    layout = worlds[("lab", "extra-wall")].layout
    (x0, y0), (x1, y1) = layout.extra_wall
    assert layout.inside(np.array([x0, y0])) and layout.inside(np.array([x1, y1]))
    assert worlds[("lab", "nominal")].layout.extra_wall is None


def test_unknown_names_raise_config_error_naming_the_field():
    with pytest.raises(ConfigError, match="location.*lab"):
        get_location("moon")
    with pytest.raises(ConfigError, match="context.*robot3"):
        get_context("robot4")
