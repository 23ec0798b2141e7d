"""Terrain builders: compile, analytic height vs ray casting, mud friction, config parsing."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_sim.terrain import (
    ELEMENT_TYPES,
    MUD_PRIORITY,
    Bumps,
    Corridor,
    Flat,
    Incline,
    Mud,
    Stairs,
    Step,
    Wall,
    height_at,
    terrain_from_config,
    valid_keys,
)
from robot_sim.terrain.build import TERRAIN_GROUP, add_terrain
from rwlink.errors import ConfigError

ONE_OF_EACH = (
    Flat(),
    Incline(start_x_m=2.0, length_m=3.0, angle_deg=15.0, plateau_m=1.0, width_m=3.0),
    Step(start_x_m=-1.0, height_m=0.12, length_m=2.0, width_m=3.0),
    Stairs(start_x_m=11.0, rise_m=0.15, run_m=0.3, count=4, width_m=3.0, landing_m=0.8),
    Bumps(start_x_m=16.0, length_m=2.0, height_m=0.05, spacing_m=0.3, width_m=3.0),
    Mud(start_x_m=19.0, length_m=2.0, width_m=3.0),
    Wall(x_m=5.0, y_m=2.5, length_m=4.0, yaw_deg=30.0, height_m=1.0, thickness_m=0.1),
    Corridor(start_x_m=22.0, length_m=5.0, width_m=1.5, height_m=1.0),
)


def _compile(elements) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    add_terrain(spec, elements)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _ray_height(model, data, x: float, y: float) -> float:
    geomid = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]),
                         None, 1, -1, geomid)
    return 5.0 - dist if dist >= 0 else -math.inf


@pytest.mark.parametrize("element", ONE_OF_EACH, ids=lambda e: e.kind)
def test_every_builder_compiles_with_names_and_group(element):
    model, _ = _compile([Flat(), element])
    assert model.ngeom >= 2
    for i in range(model.ngeom):
        g = model.geom(i)
        assert g.name.startswith(("terrain/0_flat/", f"terrain/1_{element.kind}/"))
        assert model.geom_group[i] == TERRAIN_GROUP
        assert model.geom_contype[i] == 1 and model.geom_conaffinity[i] == 1


def test_all_elements_together_compile():
    model, _ = _compile(ONE_OF_EACH)
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert len(set(names)) == len(names)


def _near_planar_edge(elements, x: float, y: float, d: float = 1e-3) -> bool:
    # On a planar face the surface is affine, so its second difference vanishes; a
    # non-zero one means an edge or kink within d (1 mm) of the point.
    h = height_at(elements, x, y)
    for dx, dy in ((d, 0.0), (0.0, d)):
        hp, hm = height_at(elements, x + dx, y + dy), height_at(elements, x - dx, y - dy)
        if not (math.isfinite(hp) and math.isfinite(hm)) or abs(hp - 2 * h + hm) > 1e-9:
            return True
    return False


def test_height_at_matches_ray_casting_on_flat_tops_and_slopes():
    planar = tuple(e for e in ONE_OF_EACH if not isinstance(e, Bumps))
    model, data = _compile(planar)
    rng = np.random.default_rng(0)
    xs = rng.uniform(-2.0, 28.0, 6000)
    ys = rng.uniform(-3.5, 3.5, 6000)
    checked = 0
    kinds = set()
    for x, y in zip(xs, ys, strict=True):
        if _near_planar_edge(planar, x, y):
            continue
        expected = height_at(planar, x, y)
        assert _ray_height(model, data, x, y) == pytest.approx(expected, abs=1e-6), (x, y)
        checked += 1
        kinds.add(round(expected, 3))
    assert checked > 4000
    assert len(kinds) > 20  # slopes and many distinct tops were really sampled


def test_height_at_matches_ray_casting_on_bumps():
    bumps = Bumps(start_x_m=1.0, length_m=2.0, height_m=0.08, spacing_m=0.25, width_m=2.0)
    elements = (Flat(), bumps)
    model, data = _compile(elements)
    rng = np.random.default_rng(0)
    checked = 0
    for x, y in zip(rng.uniform(0.5, 3.5, 3000), rng.uniform(-1.5, 1.5, 3000), strict=True):
        near_foot = any(abs(abs(x - xc) - bumps.height_m) < 1e-3 for xc in bumps.centers_x_m)
        if near_foot or abs(abs(y) - bumps.width_m / 2) < 1e-3:
            continue
        expected = height_at(elements, x, y)
        assert _ray_height(model, data, x, y) == pytest.approx(expected, abs=1e-6), (x, y)
        checked += 1
    assert checked > 2500


def test_bumps_fit_within_their_length():
    b = Bumps(start_x_m=0.0, length_m=1.0, height_m=0.1, spacing_m=0.4, width_m=1.0)
    assert b.centers_x_m == pytest.approx((0.1, 0.5, 0.9))


def test_incline_profile():
    inc = Incline(start_x_m=1.0, length_m=2.0, angle_deg=45.0, plateau_m=0.0, width_m=1.0)
    assert inc.top_m == pytest.approx(2.0)
    assert inc.height(2.0, 0.0) == pytest.approx(1.0)
    assert inc.height(3.0, 0.0) == pytest.approx(2.0)
    assert inc.height(4.5, 0.0) == pytest.approx(0.5)
    assert inc.height(6.0, 0.0) == -math.inf
    assert inc.height(2.0, 0.6) == -math.inf


def test_stairs_descend_and_cliff():
    up_down = Stairs(start_x_m=0.0, rise_m=0.1, run_m=0.5, count=3, width_m=1.0, landing_m=1.0)
    # treads 0.1, 0.2, 0.3 (+landing), then 0.2, 0.1 back down, then ground.
    xs = [0.25, 0.75, 1.25, 2.25, 2.75, 3.25, 3.75]
    assert [up_down.height(x, 0.0) for x in xs] == pytest.approx(
        [0.1, 0.2, 0.3, 0.3, 0.2, 0.1, -math.inf])
    cliff = dataclasses.replace(up_down, descend=False)
    assert cliff.height(2.25, 0.0) == pytest.approx(0.3)
    assert cliff.height(2.75, 0.0) == -math.inf


def test_step_down_expressed_by_starting_on_a_block():
    terrain = (Flat(), Step(start_x_m=-2.0, height_m=0.15, length_m=4.0, width_m=3.0))
    assert height_at(terrain, 0.0, 0.0) == pytest.approx(0.15)  # robot starts on the block
    assert height_at(terrain, 2.5, 0.0) == 0.0  # ... and steps down at x = 2 m
    with pytest.raises(ConfigError, match="height_m"):
        Step(start_x_m=0.0, height_m=-0.1, length_m=1.0, width_m=1.0)


def test_height_at_without_support_is_minus_infinity():
    assert height_at([], 0.0, 0.0) == -math.inf
    assert height_at([Flat(size_m=10.0)], 6.0, 0.0) == -math.inf


def _slide_distance_model():
    """Two free 0.2 m cubes: one on plain ground (x = -5), one on a mud patch (x = 5)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    terrain = (Flat(), Mud(start_x_m=3.0, length_m=5.0, width_m=2.0, friction=0.2))
    add_terrain(spec, terrain)
    for name, x in (("ground_box", -5.0), ("mud_box", 5.0)):
        body = spec.worldbody.add_body(name=name, pos=[x, 0.0, height_at(terrain, x, 0.0) + 0.1])
        body.add_freejoint()
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1] * 3, mass=1.0)
    return spec.compile()


def test_mud_patch_friction_is_really_applied():
    model = _slide_distance_model()
    data = mujoco.MjData(model)
    for _ in range(100):  # settle onto the surfaces
        mujoco.mj_step(model, data)
    x_start = data.qpos[[0, 7]].copy()
    v0 = 2.0
    data.qvel[[0, 6]] = v0  # the same push for both boxes
    mud_geom = model.geom("terrain/1_mud/patch").id
    plane_geom = model.geom("terrain/0_flat/plane").id
    mud_box = model.geom("mud_box").id
    seen_mud_contact = False
    for _ in range(1000):
        mujoco.mj_step(model, data)
        for c in (data.contact[i] for i in range(data.ncon)):
            pair = {int(c.geom1), int(c.geom2)}
            if mud_box in pair:
                # The box touches only the patch (never the plane below) and the contact
                # uses the patch's friction, not max(box, patch).
                assert plane_geom not in pair
                assert c.friction[0] == pytest.approx(0.2)
                seen_mud_contact = seen_mud_contact or mud_geom in pair
    assert seen_mud_contact
    slid_ground, slid_mud = data.qpos[[0, 7]] - x_start
    g = 9.81
    assert slid_ground == pytest.approx(v0**2 / (2 * 1.0 * g), rel=0.2)
    assert slid_mud == pytest.approx(v0**2 / (2 * 0.2 * g), rel=0.2)
    assert slid_mud > 3 * slid_ground
    assert model.geom_priority[mud_geom] == MUD_PRIORITY


# --- configuration parsing --------------------------------------------------------------


def test_config_round_trip():
    items = [
        {"type": "flat"},
        {"type": "incline", "start_x_m": 2, "length_m": 3.0, "angle_deg": 10,
         "plateau_m": 1.0, "width_m": 3.0},
        {"type": "stairs", "start_x_m": 8.0, "rise_m": 0.15, "run_m": 0.3, "count": 3,
         "width_m": 2.0, "descend": False},
        {"type": "mud", "start_x_m": 12.0, "length_m": 2.0, "width_m": 3.0, "friction": 0.3},
    ]
    elements = terrain_from_config(items)
    assert elements[1] == Incline(2.0, 3.0, 10.0, 1.0, 3.0)
    assert isinstance(elements[1].start_x_m, float)
    assert elements[2].descend is False
    assert elements[3].friction == 0.3


def test_unknown_type_lists_valid_types():
    with pytest.raises(ConfigError) as exc:
        terrain_from_config([{"type": "lava"}])
    msg = str(exc.value)
    assert "'lava'" in msg and "terrain[0]" in msg
    for kind in ELEMENT_TYPES:
        assert kind in msg


def test_unknown_key_is_named_with_valid_keys():
    with pytest.raises(ConfigError) as exc:
        terrain_from_config([{"type": "step", "start_x_m": 1.0, "height_m": 0.1,
                              "length_m": 1.0, "width_m": 1.0, "hieght": 3}])
    msg = str(exc.value)
    assert "'hieght'" in msg
    for key in valid_keys("step"):
        assert key in msg


def test_missing_key_and_missing_type():
    with pytest.raises(ConfigError, match="missing key.*length_m"):
        terrain_from_config([{"type": "step", "start_x_m": 1.0, "height_m": 0.1,
                              "width_m": 1.0}])
    with pytest.raises(ConfigError, match="no 'type'.*flat"):
        terrain_from_config([{"friction": 1.0}])


@pytest.mark.parametrize(
    ("item", "fragment"),
    [
        ({"type": "flat", "friction": "high"}, "flat.friction must be a number, got 'high'"),
        ({"type": "flat", "friction": True}, "flat.friction must be a number"),
        ({"type": "flat", "friction": -1.0}, "flat.friction=-1.0: must be a finite number > 0"),
        ({"type": "flat", "friction": float("nan")}, "flat.friction must be finite"),
        ({"type": "stairs", "start_x_m": 0, "rise_m": 0.1, "run_m": 0.3, "count": 2.5,
          "width_m": 1}, "stairs.count must be an integer, got 2.5"),
        ({"type": "stairs", "start_x_m": 0, "rise_m": 0.1, "run_m": 0.3, "count": 2,
          "width_m": 1, "descend": "yes"}, "stairs.descend must be true or false"),
        ({"type": "incline", "start_x_m": 0, "length_m": 1, "angle_deg": 60, "plateau_m": 0,
          "width_m": 1}, "incline.angle_deg must be in (0.0, 45.0], got 60"),
        ({"type": "bumps", "start_x_m": 0, "length_m": 0.1, "height_m": 0.1, "spacing_m": 0.3,
          "width_m": 1}, "bumps.length_m must be >= 2 * height_m"),
    ],
)
def test_bad_values_name_field_and_value(item, fragment):
    with pytest.raises(ConfigError) as exc:
        terrain_from_config([item])
    assert fragment in str(exc.value)


def test_not_a_list_or_not_a_mapping():
    with pytest.raises(ConfigError, match="list"):
        terrain_from_config({"type": "flat"})
    with pytest.raises(ConfigError, match="mapping"):
        terrain_from_config(["flat"])


_ALL_KEYS = sorted({k for kind in ELEMENT_TYPES for k in valid_keys(kind)})
_values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(min_value=-3, max_value=5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2.0, max_value=50.0),
    st.text(max_size=5),
    st.lists(st.integers(), max_size=2),
    st.sampled_from(sorted(ELEMENT_TYPES)),
)
_keys = st.one_of(st.sampled_from(_ALL_KEYS + ["type"]), st.text(max_size=6), st.integers())


@st.composite
def _items(draw):
    entry = draw(st.dictionaries(_keys, _values, max_size=8))
    if draw(st.booleans()):  # usually a valid type, so the constructors get exercised
        entry["type"] = draw(st.sampled_from(sorted(ELEMENT_TYPES)))
    return entry


@settings(max_examples=400, deadline=None)
@given(st.one_of(st.lists(st.one_of(_items(), _values), max_size=4), _values))
def test_fuzz_terrain_from_config_only_raises_config_error(items):
    try:
        elements = terrain_from_config(items)
    except ConfigError:
        return
    for e in elements:  # whatever parses must also describe valid geometry
        assert all(math.isfinite(c) for p in e.primitives() for c in p.size + p.pos)


def _field_value(name: str):
    if name == "count":
        return st.one_of(st.integers(min_value=-2, max_value=600), st.floats(0, 3))
    if name == "descend":
        return st.one_of(st.booleans(), st.integers(0, 1))
    return st.one_of(
        st.floats(min_value=-10.0, max_value=60.0),
        st.floats(min_value=-2e6, max_value=2e6),
        st.floats(min_value=0.0, max_value=1e-5),
        st.sampled_from([0.0, 1e-6, 45.0, 1e6, -1e6, float("inf")]),
    )


@st.composite
def _plausible_item(draw):
    kind = draw(st.sampled_from(sorted(ELEMENT_TYPES)))
    keys = [k for k in valid_keys(kind) if draw(st.integers(0, 9)) > 0]  # mostly complete
    return {"type": kind, **{k: draw(_field_value(k)) for k in keys}}


def test_a_vanishing_plateau_is_rejected_not_compiled():
    """Found by the fuzz test below: plateau_m = 4.9e-232 parsed, and MuJoCo then
    refused the plateau geom as size 0."""
    item = {"type": "incline", "start_x_m": 0.0, "length_m": 1.0, "angle_deg": 1.0,
            "plateau_m": 4.9332836319656295e-232, "width_m": 1.0}
    with pytest.raises(ConfigError, match="plateau_m"):
        terrain_from_config([item])
    terrain_from_config([{**item, "plateau_m": 0.0}])  # no plateau at all is fine


@settings(max_examples=200, deadline=None)
@given(st.lists(_plausible_item(), min_size=1, max_size=3))
def test_fuzz_whatever_parses_also_compiles(items):
    try:
        elements = terrain_from_config(items)
    except ConfigError:
        return
    spec = mujoco.MjSpec()
    add_terrain(spec, elements)
    spec.compile()
    assert not math.isnan(height_at(elements, 0.0, 0.0))
