"""Artifacts: the terrain element, the plant's camera detector (field of view, range, line
of sight, distance, false positives) and their confirmation on the perception PC."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from perception.core import PerceptionCore, PerceptionInputs
from perception.tracker import ArtifactTracker, TrackerParams
from robot_sim.sensors.artifact_detector import ArtifactDetector, DetectorParams, artifact_bodies
from robot_sim.terrain import ARTIFACT_SIZES_M, Artifact, height_at, terrain_from_config
from robot_sim.terrain.build import add_terrain
from rwlink.errors import ConfigError
from rwlink.messages import ARTIFACT_CLASSES, LocomotionState

TICK_S = 0.0025
BASE = """<mujoco><worldbody><body name="base" pos="0 0 0.5"><freejoint/>
<geom type="box" size="0.5 0.3 0.15" group="0"/></body></worldbody></mujoco>"""


def world(items: list[dict]) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec.from_string(BASE)
    add_terrain(spec, terrain_from_config([{"type": "flat"}, *items]))
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def test_artifact_element_is_validated_and_a_body_of_its_class() -> None:
    assert set(ARTIFACT_SIZES_M) == set(ARTIFACT_CLASSES)
    with pytest.raises(ConfigError, match="valid classes: backpack"):
        terrain_from_config([{"type": "artifact", "artifact_class": "radio", "x_m": 1, "y_m": 0}])
    with pytest.raises(ConfigError, match="y_m"):
        terrain_from_config([{"type": "artifact", "artifact_class": "drill", "x_m": 1}])
    with pytest.raises(ConfigError, match="z_m"):
        Artifact("drill", 1.0, 0.0, z_m=-0.1)
    with pytest.raises(ConfigError, match="unknown"):
        Artifact(["drill"], 1.0, 0.0)  # type: ignore[arg-type]
    els = terrain_from_config([{"type": "flat"},
                               {"type": "artifact", "artifact_class": "survivor", "x_m": 4,
                                "y_m": 1, "yaw_deg": 90}])
    assert height_at(els, 4.0, 1.3) == pytest.approx(0.9)  # turned: 0.7 m along y
    assert height_at(els, 4.3, 1.0) == 0.0
    m, d = world([{"type": "artifact", "artifact_class": "survivor", "x_m": 4, "y_m": 1},
                  {"type": "artifact", "artifact_class": "cube", "x_m": -2, "y_m": 0, "z_m": 0.2}])
    arts = artifact_bodies(m)
    assert [(a.artifact_class, a.centre_W_m.tolist()) for a in arts] == [
        ("survivor", [4.0, 1.0, 0.45]), ("cube", [-2.0, 0.0, 0.275])]
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, arts[0].body_id) == \
        "terrain/1_artifact/survivor"
    # A ray down onto it finds its top, as height_at says.
    geomid = np.zeros(1, np.int32)
    z = 5.0 - mujoco.mj_ray(m, d, np.array([4.0, 1.0, 5.0]), np.array([0.0, 0.0, -1.0]),
                            None, 1, -1, geomid)
    assert z == pytest.approx(height_at(els, 4.0, 1.0))
    assert m.geom_bodyid[geomid[0]] == arts[0].body_id


def test_visibility_needs_field_of_view_range_and_line_of_sight() -> None:
    items = [
        {"type": "artifact", "artifact_class": "backpack", "x_m": 5, "y_m": 0.5},  # seen
        {"type": "artifact", "artifact_class": "drill", "x_m": 1, "y_m": 4},  # 76 deg aside
        {"type": "artifact", "artifact_class": "helmet", "x_m": 11, "y_m": 0},  # too far
        {"type": "artifact", "artifact_class": "rope", "x_m": 6, "y_m": -3},  # behind the wall
        {"type": "wall", "x_m": 4, "y_m": -2, "length_m": 1.0, "yaw_deg": 0, "height_m": 1.0,
         "thickness_m": 0.1},
        {"type": "artifact", "artifact_class": "phone", "x_m": -4, "y_m": 0.2},  # behind
    ]
    m, d = world(items)
    det = ArtifactDetector(m, DetectorParams(), TICK_S, np.random.default_rng(0))
    names = [a.artifact_class for a in det.artifacts]
    idx, p_S = det.visible(d, 0)  # the front camera
    assert [names[i] for i in idx] == ["backpack"]
    cam = det.mounts[0]
    want = np.array([5.0, 0.5, 0.25]) - (np.array([0.0, 0.0, 0.5]) + cam.pos_B_m)
    assert p_S[0] == pytest.approx(want)
    idx, _ = det.visible(d, 1)  # the rear camera
    assert [names[i] for i in idx] == ["phone"]
    # Without the wall, the rope is in sight.
    m2, d2 = world(items[:4] + items[5:])
    idx, _ = ArtifactDetector(m2, DetectorParams(), TICK_S, np.random.default_rng(0)).visible(d2, 0)
    assert sorted(names[i] for i in idx) == ["backpack", "rope"]


def _rate(m, d, params, n_frames: int, rng_seed: int) -> tuple[float, np.ndarray]:
    det = ArtifactDetector(m, params, TICK_S, np.random.default_rng(rng_seed))
    true_S = det.visible(d, 0)[1]
    hits, errs = 0, []
    for f in range(n_frames):
        frame = det.detect(d, f * det.period_ticks)[0]
        assert frame.sensor == "camera_front"
        for x in frame.detections:
            hits += 1
            errs.append(np.array(x.position_S_m) - true_S[0])
    return hits / n_frames, np.array(errs)


@pytest.mark.parametrize("x_m", [2.5, 9.0])
def test_detection_probability_and_noise_follow_distance(x_m: float) -> None:
    m, d = world([{"type": "artifact", "artifact_class": "extinguisher", "x_m": x_m, "y_m": 0}])
    p = DetectorParams(false_positives_per_frame=0.0)
    rate, err = _rate(m, d, p, 2000, 1)
    r = float(np.linalg.norm(ArtifactDetector(m, p, TICK_S, np.random.default_rng(0))
                             .visible(d, 0)[1][0]))
    pd = float(p.detection_probability(r))
    assert rate == pytest.approx(pd, abs=4 * math.sqrt(pd * (1 - pd) / 2000))
    assert err.std(axis=0) == pytest.approx([p.position_std(r)] * 3, rel=0.15)
    assert p.detection_probability(2.0) > p.detection_probability(9.0) > 0
    assert p.detection_probability(10.5) == 0.0


def test_false_positives_come_at_the_stated_rate() -> None:
    m, d = world([])
    p = DetectorParams()
    det = ArtifactDetector(m, p, TICK_S, np.random.default_rng(2))
    frames = 20000
    n = sum(len(f.detections) for k in range(0, frames * det.period_ticks // 2, 1)
            for f in det.detect(d, k))
    lam = frames * p.false_positives_per_frame
    assert n == pytest.approx(lam, abs=4 * math.sqrt(lam))
    # At least 2 raw false detections per 100 m at the robot's top speed, 4.5 m/s.
    per_s = p.false_positives_per_frame * p.rate_hz * len(p.cameras)
    assert per_s * 100.0 / 4.5 >= 2.0


def test_tracker_confirms_repeated_views_and_drops_isolated_false_positives() -> None:
    rng = np.random.default_rng(3)
    tr = ArtifactTracker(TrackerParams())
    truth = np.array([6.0, -2.0, 0.3])
    for f in range(40):  # 8 s at 5 Hz, detected in 60 % of the frames
        t = 0.2 * f
        cls, pos, cov, score = [], [], [], []
        if rng.random() < 0.6:
            cls.append("drill")
            pos.append(truth + rng.normal(0, 0.15, 3))
            cov.append(np.eye(3) * 0.15**2)
            score.append(0.7)
        if f % 7 == 3:  # isolated false positives, here and there
            cls.append(str(rng.choice(ARTIFACT_CLASSES)))
            pos.append(rng.uniform(-10, 10, 3))
            cov.append(np.eye(3) * 0.2**2)
            score.append(0.4)
        tr.update(t, cls, np.array(pos).reshape(-1, 3), np.array(cov).reshape(-1, 3, 3),
                  np.array(score))
    tr.expire(20.0)
    (conf,) = tr.confirmed
    assert conf.artifact_class == "drill" and conf.views >= 15
    err = conf.position - truth
    assert float(err @ np.linalg.solve(conf.covariance, err)) < 16.3  # chi2(3) 0.999
    assert conf.to_msg().confidence > 0.99
    assert tr.stats.tracks_started >= 6 and tr.tracks == [conf]
    with pytest.raises(ConfigError, match="confirm_views"):
        TrackerParams(confirm_views=0)


def _pose(k: int, pos: np.ndarray) -> LocomotionState:
    return LocomotionState(k, k * TICK_S, pos.tolist(), [1.0, 0.0, 0.0, 0.0], [0.0] * 3,
                           [0.0] * 3, [True] * 4, [0.0] * 12, [0.0, 0.0, 1.0], 0.0, 0.0,
                           [0.0] * 3, 0.0, "wbc", 0, 0.0)


@pytest.mark.parametrize("odom_offset", [0.0, 0.4])
def test_perception_reports_confirmed_artifacts_in_the_odometry_frame(odom_offset: float) -> None:
    """The plant's detector -> the perception core: the artifact is confirmed where the
    EKF's frame puts it (a drifted estimate moves it with it; truth is never used)."""
    m, d = world([{"type": "artifact", "artifact_class": "vent", "x_m": 6, "y_m": 1}])
    det = ArtifactDetector(m, DetectorParams(), TICK_S, np.random.default_rng(4))
    core = PerceptionCore()
    report = None
    for k in range(1, 1201):  # 3 s, driving forward at 0.5 m/s
        d.qpos[0] = 0.5 * k * TICK_S
        poses = (_pose(k, d.qpos[0:3] + [odom_offset, 0.0, 0.0]),) if k % 4 == 0 else ()
        out = core.step(PerceptionInputs(k, k * TICK_S, poses, (), tuple(det.detect(d, k))))
        report = out.artifacts or report
    assert report is not None
    (a,) = report.artifacts
    assert a.artifact_class == "vent" and a.views >= 3
    want = np.array([6.0 + odom_offset, 1.0, 0.2])
    assert np.linalg.norm(np.array(a.position_m) - want) < 0.25
    assert core.stats()["artifacts_confirmed"] == 1
