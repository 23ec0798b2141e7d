"""The plant core: MuJoCo model of the wheeled ANYmal on its terrain, with sensors.

Pure computation, no middleware: ``step(targets)`` advances one exchange tick
(several physics substeps) and ``sense()`` / ``truth()`` read the result. The
ideal-actuator path evaluates the joint-level command (PD + feed-forward) at
every physics substep and clips it to the drive limits, as a perfect drive
would; the emulated drives (``actuator_emulator``) replace exactly this part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from robot_model import JOINT_NAMES, LEGS, wheel_geom_name
from robot_model.robot import load_description
from robot_sim.config import PlantConfig
from robot_sim.description import build_mjspec, wheel_contacts_mj
from robot_sim.joint_law import apply_joint_law
from robot_sim.nan_guard import NanGuard
from robot_sim.sensors import EncoderModel, ImuModel
from robot_sim.terrain import height_at
from robot_sim.terrain.build import GEOM_PREFIX, add_terrain

N = len(JOINT_NAMES)
#: Start the robot this far above its touching height so contacts settle without a jolt.
DROP_CLEARANCE_M = 0.002
#: MuJoCo warnings after which it has zeroed a bad ctrl or reset the state itself.
_BAD_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                 mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)


@dataclass
class JointTargets:
    """Joint-level command, (16,) each: tau = tau_ff + kp (q_des - q) + kd (dq_des - dq)."""

    q_des: np.ndarray
    dq_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray

    @staticmethod
    def zero() -> JointTargets:
        z = np.zeros(N)
        return JointTargets(z.copy(), z.copy(), z.copy(), z.copy(), z.copy())


@dataclass(frozen=True)
class Sensing:
    """What the robot senses. imu (3,) each in the base/IMU frame; joints (16,)."""

    imu_accel_mps2: np.ndarray
    imu_gyro_radps: np.ndarray
    joint_pos_rad: np.ndarray
    joint_vel_radps: np.ndarray
    joint_tau_nm: np.ndarray


@dataclass(frozen=True)
class Truth:
    """Ground truth. pos (3,) W; quat (4,) wxyz B->W; linvel (3,) W; angvel (3,) B;
    joints (16,); wheel_contact (4,) bool; body_contact: a non-wheel geom touches terrain."""

    base_pos_m: np.ndarray
    base_quat_wxyz: np.ndarray
    base_linvel_mps: np.ndarray
    base_angvel_radps: np.ndarray
    joint_pos_rad: np.ndarray
    joint_vel_radps: np.ndarray
    joint_tau_nm: np.ndarray
    wheel_contact: np.ndarray
    body_contact: bool


def tilt_rad(quat_wxyz: np.ndarray) -> float:
    """Angle between the base z axis and world z, rad."""
    w, x, y, z = quat_wxyz
    zz = 1.0 - 2.0 * (x * x + y * y)  # R[2, 2]
    return math.acos(max(-1.0, min(1.0, zz)))


class Plant:
    """The wheeled ANYmal in MuJoCo.

    Args:
        cfg: plant configuration.
        rng: the plant's random generator (sensor noise); two streams are split from it.
        dump_dir: where the NaN guard writes ``nan_dump.npz`` (None: don't write).
    """

    def __init__(self, cfg: PlantConfig, rng: np.random.Generator,
                 dump_dir: Path | None = None) -> None:
        self.cfg = cfg
        self.desc = load_description()
        spec = build_mjspec(timestep_s=cfg.physics_dt_s)
        add_terrain(spec, cfg.terrain)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        imu_rng, enc_rng, self._start_rng = rng.spawn(3)
        self.imu = ImuModel(cfg.imu, imu_rng)
        self.encoders = EncoderModel(cfg.encoders, enc_rng)
        self.guard = NanGuard(cfg.nan_history_ticks, dump_dir, cfg.tick_s)
        m = self.model
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids], dtype=np.int64)
        self._vadr = np.array([m.jnt_dofadr[j] for j in jids], dtype=np.int64)
        self._act = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
                              for n in JOINT_NAMES], dtype=np.int64)
        if (self._act < 0).any():
            raise ValueError("every joint needs an actuator named after it")
        self._limit = np.array(self.desc.effort_limits, float)
        self._vlimit = np.array(self.desc.velocity_limits, float)
        self._wheel_geoms = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM,
                                                        wheel_geom_name(leg)) for leg in LEGS])
        self._wheel_index = {int(g): i for i, g in enumerate(self._wheel_geoms)}
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        self._is_terrain = np.array([n.startswith(GEOM_PREFIX) for n in names])
        self._acc_adr = m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "imu_acc")]
        self._gyr_adr = m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "imu_gyro")]
        self.tick = 0
        self._tau = np.zeros(N)
        self.reset()

    @property
    def sim_time_s(self) -> float:
        return self.tick * self.cfg.tick_s

    def reset(self) -> None:
        """Standing pose at the configured start, wheels just above the terrain, at rest."""
        d, s = self.data, self.cfg.start
        mujoco.mj_resetData(self.model, d)
        qpos = self.desc.qpos_stand_mj()
        yaw = math.radians(s.yaw_deg)
        ground = max(height_at(self.cfg.terrain, s.x_m, s.y_m), 0.0)
        qpos[0:3] = (s.x_m, s.y_m, ground + self.desc.stand_base_height_m + DROP_CLEARANCE_M)
        qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        jitter = self._start_rng.uniform(-s.joint_jitter_rad, s.joint_jitter_rad, N)
        jitter[3::4] = 0.0  # wheels: their angle is arbitrary anyway
        qpos[self._qadr] += jitter
        d.qpos[:] = qpos
        # The jitter moves the wheels: lift the base so the lowest wheel clears the
        # terrain under it by DROP_CLEARANCE_M.
        mujoco.mj_kinematics(self.model, d)
        lowest = min(c[2] - max(height_at(self.cfg.terrain, c[0], c[1]), 0.0)
                     for c in wheel_contacts_mj(self.model, d, self.desc))
        d.qpos[2] += DROP_CLEARANCE_M - lowest
        mujoco.mj_forward(self.model, d)
        self.tick = 0
        self._tau[:] = 0.0
        self._imu_mean: tuple[np.ndarray, np.ndarray] | None = None  # tick_mean sampling
        self.start_height_m = float(d.qpos[2]) - DROP_CLEARANCE_M - ground

    def wheel_centres_m(self) -> np.ndarray:
        """(4, 3) wheel centres (LEGS order), W [m] (ground truth, for evaluation)."""
        return self.data.geom_xpos[self._wheel_geoms].copy()

    def ground_height_m(self, x_m: float, y_m: float) -> float:
        """Terrain height [m] at world (x, y), as the start pose takes it (0 where no
        element has a surface)."""
        return max(height_at(self.cfg.terrain, x_m, y_m), 0.0)

    def step(self, u: JointTargets) -> None:
        """Advance one tick: ``substeps`` physics steps with the ideal actuators."""
        m, d = self.model, self.data
        bad_before = [d.warning[w].number for w in _BAD_WARNINGS]
        mean_imu = self.cfg.imu.sampling == "tick_mean"
        acc_sum, gyr_sum = np.zeros(3), np.zeros(3)
        f = np.array  # fresh float64 copies: the targets may be read-only views
        law = (f(u.tau_ff, float), f(u.kp, float), f(u.kd, float), f(u.q_des, float),
               f(u.dq_des, float), self._limit, self._vlimit)
        tau = np.empty(len(self._qadr))
        for _ in range(self.cfg.substeps):
            if not apply_joint_law(d.qpos, d.qvel, self._qadr, self._vadr, self._act, *law,
                                   tau, d.ctrl):
                break  # not finite: the guard sees and dumps the bad state
            mujoco.mj_step(m, d)
            if mean_imu:
                acc_sum += d.sensordata[self._acc_adr:self._acc_adr + 3]
                gyr_sum += d.sensordata[self._gyr_adr:self._gyr_adr + 3]
        if mean_imu:
            n = self.cfg.substeps
            self._imu_mean = (acc_sum / n, gyr_sum / n)
        self._tau = tau
        self.tick += 1
        mj_bad = any(d.warning[w].number > b
                     for w, b in zip(_BAD_WARNINGS, bad_before, strict=True))
        self.guard.check(self.tick, d.qpos, d.qvel, d.ctrl, mj_bad)
        self.guard.record(self.tick, d.qpos, d.qvel, d.ctrl)

    def sense(self) -> Sensing:
        d = self.data
        if self._imu_mean is not None:
            acc, gyr = self._imu_mean
        else:
            acc = d.sensordata[self._acc_adr:self._acc_adr + 3]
            gyr = d.sensordata[self._gyr_adr:self._gyr_adr + 3]
        acc_m, gyr_m = self.imu.measure(acc, gyr, self.cfg.tick_s)
        q_m, dq_m = self.encoders.measure(d.qpos[self._qadr], d.qvel[self._vadr])
        return Sensing(acc_m, gyr_m, q_m, dq_m, self._tau.copy())

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The joints' true position (16,) rad and velocity (16,) rad/s, copies: what
        :meth:`truth` reports, without its contact scan."""
        d = self.data
        return d.qpos[self._qadr].copy(), d.qvel[self._vadr].copy()

    def truth(self) -> Truth:
        d = self.data
        # Contacts between a robot geom and the terrain, as arrays: iterating d.contact
        # through the bindings cost ~20 us per contact, more than a physics step.
        g = d.contact.geom  # (ncon, 2)
        t = self._is_terrain[g]
        robot = np.where(t[:, 0], g[:, 1], g[:, 0])[t[:, 0] != t[:, 1]].tolist()
        wheel = np.zeros(4, dtype=bool)
        body = False
        for r in robot:
            i = self._wheel_index.get(r)
            if i is None:
                body = True
            else:
                wheel[i] = True
        return Truth(
            base_pos_m=d.qpos[0:3].copy(), base_quat_wxyz=d.qpos[3:7].copy(),
            base_linvel_mps=d.qvel[0:3].copy(), base_angvel_radps=d.qvel[3:6].copy(),
            joint_pos_rad=d.qpos[self._qadr].copy(), joint_vel_radps=d.qvel[self._vadr].copy(),
            joint_tau_nm=self._tau.copy(), wheel_contact=wheel, body_contact=body,
        )

    def fallen(self, truth: Truth) -> bool:
        """A fall per ``cfg.falls``: too much tilt, or the body on the ground after the grace time."""
        return self.fall_cause(truth) is not None

    def fall_cause(self, truth: Truth) -> str | None:
        """Why ``truth`` is a fall: "tilt" (past ``cfg.falls.max_tilt_deg``),
        "body_contact" (a body but the wheels on the ground after the grace time), or
        None (no fall)."""
        f = self.cfg.falls
        if tilt_rad(truth.base_quat_wxyz) > math.radians(f.max_tilt_deg):
            return "tilt"
        return "body_contact" if truth.body_contact and self.sim_time_s > f.grace_s else None
