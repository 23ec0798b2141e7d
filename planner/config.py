"""The planner's configuration (the ``planner`` section of a mission file), in one file:
:class:`PlannerConfig` and the whole-body MPC's parameters (horizon, weights, limits,
solver settings: :class:`MpcParams`, :class:`CostWeights`, :class:`SolverSettings`).

Importable without the planner itself (no MPC, no piqp, no Pinocchio), so that parsing a
mission does not load the node. Units are in the field names or docstrings. Variants are
made with ``dataclasses.replace``; every record validates itself at construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from motion.gait import gait_by_name
from planner.step_reflex import StepReflexParams
from rwlink.config import positive, positive_fields
from rwlink.errors import ConfigError

Integrator = Literal["euler", "rk2"]
INTEGRATORS: tuple[str, ...] = ("euler", "rk2")


@dataclass(frozen=True)
class CostWeights:
    """Diagonal weights of the running cost (eq 5.3), l = 1/2 x~'Q x~ + 1/2 u~'R u~.

    Triplets are per axis. Orientation is ZYX Euler (roll, pitch, yaw) [1/rad^2];
    position [1/m^2]; body angular rate [s^2/rad^2]; CoM linear velocity (world)
    [s^2/m^2]; leg joint positions to the nominal stance [1/rad^2]; contact forces
    to the gravity-compensating distribution [1/N^2]; leg joint velocities [s^2/rad^2].
    ``terminal_scale`` multiplies Q at the last node (a crude terminal cost phi).
    """

    orientation: tuple[float, float, float] = (200.0, 200.0, 100.0)
    position: tuple[float, float, float] = (100.0, 100.0, 400.0)
    angular_rate: tuple[float, float, float] = (2.0, 2.0, 2.0)
    linear_velocity: tuple[float, float, float] = (20.0, 20.0, 20.0)
    joint_position: float = 5.0
    force: float = 1e-4
    joint_velocity: float = 0.5
    terminal_scale: float = 5.0

    def __post_init__(self) -> None:
        for name in ("orientation", "position", "angular_rate", "linear_velocity"):
            vals = tuple(float(v) for v in getattr(self, name))
            if len(vals) != 3:
                raise ConfigError(f"CostWeights.{name} needs 3 values (x, y, z), got {len(vals)}")
            for i, v in enumerate(vals):
                positive("CostWeights", f"{name}[{i}]", v, allow_zero=True)
        positive_fields(self, "joint_position", "terminal_scale", allow_zero=True)
        # R must be positive definite (eq 5.3), or the QP loses strict convexity in u.
        positive_fields(self, "force", "joint_velocity")


#: piqp's sparse KKT backends (piqp.KKTSolver members).
KKT_SOLVERS = ("sparse_ldlt", "sparse_multistage")


@dataclass(frozen=True)
class SolverSettings:
    """SQP and QP settings.

    rti_iterations: SQP iterations per :meth:`WholeBodyMpc.solve` (1 = real-time iteration).
    qp_max_iter: piqp iteration cap.
    qp_eps_abs, qp_eps_rel: piqp tolerances.
    qp_kkt_solver: piqp's KKT backend (``KKT_SOLVERS``). ``sparse_multistage`` exploits the
        stage-wise block structure of the multiple-shooting QP: same iterations and
        solution (to ~1e-10) as ``sparse_ldlt``, ~1.6x faster on the hybrid-trot QPs.
    max_state_step: a QP step whose state part exceeds this in the infinity norm (mixed
        units: rad, m, rad/s, m/s) is treated as divergence and rejected.
    max_defect: after the step, a dynamics defect above this (infinity norm) is divergence.
    step_tol: SQP stops early when the step's infinity norm (forces scaled by 1/(m g)) falls
        below this.
    defect_iterations: further SQP iterations allowed when the dynamics defect after the
        ``rti_iterations`` still exceeds ``max_defect`` (0, the default: reject the plan at
        once). One real-time iteration from a warm start far from the measured state (a
        wheel held back by a step, the leg moved where the last plan did not put it) can
        leave a defect above 0.5: measured on step_up, the five solves rejected as
        ``diverged`` after the first wheel was held back were all ``solved`` with three
        iterations in all.
    """

    rti_iterations: int = 1
    qp_max_iter: int = 60
    qp_eps_abs: float = 1e-6
    qp_eps_rel: float = 1e-7
    qp_kkt_solver: str = "sparse_multistage"
    max_state_step: float = 5.0
    max_defect: float = 0.5
    step_tol: float = 1e-6
    defect_iterations: int = 0

    def __post_init__(self) -> None:
        positive_fields(self, "defect_iterations", allow_zero=True)
        if self.rti_iterations < 1 or self.qp_max_iter < 1:
            raise ConfigError(f"rti_iterations={self.rti_iterations} and qp_max_iter={self.qp_max_iter} "
                              "must be >= 1")
        positive_fields(self, "qp_eps_abs", "qp_eps_rel", "max_state_step", "max_defect", "step_tol")
        if self.qp_kkt_solver not in KKT_SOLVERS:
            raise ConfigError(f"SolverSettings.qp_kkt_solver={self.qp_kkt_solver!r}; valid: "
                              f"{', '.join(KKT_SOLVERS)}")


@dataclass(frozen=True)
class MpcParams:
    """Whole-body MPC parameters.

    dt_s: node spacing [s]; horizon_s: horizon T [s] (N = round(T / dt) intervals).
    integrator: ``"euler"`` or ``"rk2"`` (explicit midpoint) for the discretisation.
    friction_coeff: Coulomb friction mu of the (inscribed) friction pyramid.
    min_normal_force_n, max_normal_force_n: bounds on a ground leg's normal force [N].
    swing_apex_m: apex of the swing height profile along the terrain normal [m].
    nominal_swing_s: swing duration [s] assumed for a swing cut by the start or the end of
        the horizon (its true lift-off or touch-down lies outside the contact sequence).
    joint_velocity_limit_radps: |u_j| bound [rad/s] (defaults to the drives' 7.5 rad/s).
    weights, solver: see :class:`CostWeights`, :class:`SolverSettings`.
    """

    dt_s: float = 0.05
    horizon_s: float = 1.0
    integrator: Integrator = "rk2"
    friction_coeff: float = 0.6
    min_normal_force_n: float = 0.0
    max_normal_force_n: float = 600.0
    swing_apex_m: float = 0.08
    nominal_swing_s: float = 0.425
    joint_velocity_limit_radps: float = 7.5
    weights: CostWeights = field(default_factory=CostWeights)
    solver: SolverSettings = field(default_factory=SolverSettings)

    def __post_init__(self) -> None:
        positive_fields(self, "dt_s", "horizon_s", "friction_coeff", "max_normal_force_n",
                        "nominal_swing_s", "joint_velocity_limit_radps")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"MpcParams.integrator={self.integrator!r}; valid: {', '.join(INTEGRATORS)}")
        if not 0 <= self.min_normal_force_n < self.max_normal_force_n:
            raise ConfigError(f"normal force bounds [{self.min_normal_force_n}, {self.max_normal_force_n}] N "
                              "need 0 <= min < max")
        positive_fields(self, "swing_apex_m", allow_zero=True)
        if self.n_intervals < 1:
            raise ConfigError(f"horizon_s={self.horizon_s} < dt_s={self.dt_s}: empty horizon")

    @property
    def n_intervals(self) -> int:
        """N, the number of shooting intervals (inputs); there are N + 1 state nodes."""
        return int(round(self.horizon_s / self.dt_s))


@dataclass(frozen=True)
class PlannerConfig:
    """The whole-body MPC process on the LPC (off by default).

    period_ticks: it plans every this many ticks (8 = 50 Hz) from the loop's
    LocomotionState; latency_ticks: its plan is used from that many ticks later (the
    modeled compute time; in lockstep the loop waits for it there). gait: the contact
    sequence it plans with: a gait of the library (``trot`` ...) or ``generated``
    (online, from the kinematic leg utilities, thesis section 5.5.2). step_reflex:
    the blind step reflex of ``planner.step_reflex`` (used by ``step_up``, with the loop's
    step hold: docs/notes/blind-step-up.md); step_reflex_params: its parameters
    (``planner.step_reflex.StepReflexParams``). mpc: the MPC's own parameters
    (:class:`MpcParams`: horizon, swing apex, weights, solver settings).
    """

    enabled: bool = False
    period_ticks: int = 8
    latency_ticks: int = 8
    gait: str = "trot"
    step_reflex: bool = False
    step_reflex_params: StepReflexParams = field(default_factory=StepReflexParams)
    mpc: MpcParams = field(default_factory=MpcParams)

    def __post_init__(self) -> None:
        if not 1 <= self.period_ticks <= 400:
            raise ConfigError(f"period_ticks={self.period_ticks}: must lie in [1, 400]")
        if not 1 <= self.latency_ticks <= 400:
            raise ConfigError(f"latency_ticks={self.latency_ticks}: must lie in [1, 400]")
        if self.gait != "generated":
            try:
                gait_by_name(self.gait)
            except ConfigError as e:
                raise ConfigError(f"gait: {e} (or: generated)") from None
