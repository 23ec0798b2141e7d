"""Where everything goes in a recording: timeline, entity paths, colours, plotted codes.

The blueprint (:mod:`.blueprint`) is laid out on these paths and the loggers write them;
neither names a path of its own.
"""

from __future__ import annotations

from motion.plan import OK_STATUSES

TIMELINE = "sim_time"
LEGS = ("LF", "RF", "LH", "RH")
LEG_JOINTS3 = ("HAA", "HFE", "KFE")
LEG_JOINTS4 = ("HAA", "HFE", "KFE", "WHEEL")

# -- 3D ----------------------------------------------------------------------------------
WORLD = "world"
ROBOT = "world/robot"                    # /<body> Transform3D; /<body>/<mesh> Mesh3D (static)
BASE_TRUTH = "world/base/truth"          # ground-truth base pose (Transform3D + axes)
BASE_ESTIMATE = "world/base/estimate"    # the estimator's base pose (Transform3D, axes, ghost box)
FOLLOW = "world/base/follow"             # what the follow camera tracks (see FOLLOW_DISTANCE_M)
CONTACTS = "world/contacts"              # contact points of the wheels in contact (Points3D)
CONTACT_FORCES_EST = "world/contact_forces/estimate"  # estimated contact forces (Arrows3D)
TERRAIN_NORMAL_EST = "world/terrain_normal/estimate"  # estimated terrain normal (Arrows3D)
WHEEL_DIRECTIONS = "world/wheel_directions"  # rolling direction of each wheel (Arrows3D)
PLAN = "world/plan"                      # the latest sampled MPC plan (cleared when stale)
PLAN_BASE = "world/plan/base"            # planned base (torso) positions, t0..t0+T (LineStrips3D)
PLAN_COM = "world/plan/com"              # planned CoM positions, t0..t0+T (LineStrips3D)
PLAN_FORCES = "world/plan/forces"        # planned contact forces, first node (Arrows3D)
TERRAIN = "world/terrain"                # /<i>_<kind> Boxes3D / Cylinders3D (static)
# -- time series -------------------------------------------------------------------------
TS = "ts"
TS_BASE = "ts/base"        # velocity|yaw_rate|height/{truth,command}, attitude, position, angular_velocity
TS_LEGS = "ts/legs"        # /<LEG>/{q, tau, wheel_speed}                         (truth)
TS_COMMAND = "ts/command"  # /<LEG>/{q_des, wheel_speed_des, tau_ff, kp, kd}  (controller, ideal)
TS_DRIVES = "ts/drives"    # /<BUS>/{q_des, wheel_speed_des, tau_ff, kp, kd}  (drives, via CAN)
TS_IMU = "ts/imu"          # accel, gyro                        (SensorFrame or ImuSample)
# Statistics are grouped stat first, so that a plot selects one stat of every node (bus)
# as one subtree (an entity filter has no wildcard but the trailing /**):
TS_NODES = "ts/nodes"      # /<stat>/<node>  (rate_hz, deadline_misses, deadline_misses_at_plant, ...)
TS_CAN = "ts/can"          # /{load_pct, errors, dropped}/<BUS>          (drive nodes' stats)
TS_HEALTH = "ts/drive_health"  # /{state, errors, temperature_c}/<BUS>: worst state, active
#                                errors, hottest winding of the bus's drives (drive nodes' stats)
TS_LOCO = "ts/locomotion"  # estimator_error/{position, velocity}, solve_ms, qp_failures, mode
TS_PLANNER = "ts/planner"  # status_ok (1/0), solve_ms, iterations              (MpcPlanMsg)
# -- discrete and text -------------------------------------------------------------------
GAIT = "gait"              # /<LEG> StateChange "stance" | "swing" (wheel contact, truth)
CONTACT_SCHEDULE = "contacts"  # /{estimated,truth,planned}: Scalars, leg i at i + 0.8 * contact
NODES = "nodes"            # /<node> StateChange (heartbeat state)
MISSION_INFO = "mission/info"      # TextDocument (markdown), static
MISSION_EVENTS = "mission/events"  # TextLog: node transitions, stop, dropped payloads

BASE_FORWARD = f"{TS_BASE}/forward_speed"  # /{truth, estimate, command, reference} [m/s]
BASE_VELOCITY_CMD = f"{BASE_FORWARD}/command"      # forward speed command (LocomotionState)
BASE_VELOCITY_REF = f"{BASE_FORWARD}/reference"    # WBC reference, on the estimated heading
BASE_VELOCITY_EST = f"{BASE_FORWARD}/estimate"     # EKF velocity on the estimated heading
BASE_FORWARD_TRUTH = f"{BASE_FORWARD}/truth"
BASE_YAW_RATE_CMD = f"{TS_BASE}/yaw_rate/command"
BASE_YAW_RATE_REF = f"{TS_BASE}/yaw_rate/reference"
BASE_YAW_RATE_EST = f"{TS_BASE}/yaw_rate/estimate"
PATH_TRUTH = "world/paths/truth"        # the true base path (Trail: /done, /recent)
PATH_ESTIMATE = "world/paths/estimate"  # the estimated base path (Trail)

#: Plan statuses whose arrays are fresh (``planner.mpc.plan.MpcPlan.ok``).
PLAN_OK_STATUSES = OK_STATUSES
#: Controller modes as numbers for plotting.
MODE_CODE = {"stand": 0, "wbc": 1, "fallback": 2}
#: Drive firmware states as numbers for plotting (higher is better).
DRIVE_STATE_CODE = {"FAULT": -1, "DISABLED": 0, "READY": 1, "OPERATIONAL": 2}
#: The per-node statistics plotted (the nodes tab); the rest stay in report.json.
STAT_KEYS = ("rate_hz", "deadline_misses", "decode_errors", "solve_ms_p99")

# -- colours -----------------------------------------------------------------------------
#: Series colours by role, wherever a quantity is shown as truth, estimate, command and
#: reference; by component (x, y, z; roll, pitch, yaw); by joint (HAA, HFE, KFE, WHEEL:
#: the components' colours and grey). Desired joint values: the joint's colour, lighter.
ROLE_RGBA = {"truth": (30, 30, 30, 255), "estimate": (0, 120, 215, 255),
             "command": (150, 150, 150, 255), "reference": (235, 120, 0, 255)}
XYZ_RGBA = ((214, 39, 40, 255), (44, 160, 44, 255), (31, 119, 180, 255))
JOINT_RGBA = (*XYZ_RGBA, (110, 110, 110, 255))
JOINT_DES_RGBA = ((240, 150, 150, 255), (150, 215, 150, 255), (150, 190, 235, 255),
                  (185, 185, 185, 255))
PATH_TRUTH_RGBA = (245, 245, 245, 255)
#: One colour per leg (and so per CAN bus) wherever series are per leg.
LEG_RGBA = {"LF": (31, 119, 180, 255), "RF": (255, 127, 14, 255), "LH": (44, 160, 44, 255),
            "RH": (148, 103, 189, 255)}
STANCE_RGBA = 0x2E9E4FFF
SWING_RGBA = 0xD9822BFF
NODE_STATES = ("starting", "ready", "running", "waiting", "stopping", "done", "failed")
NODE_STATE_RGBA = (0x9E9E9EFF, 0x64B5F6FF, 0x43A047FF, 0xFBC02DFF, 0x8D6E63FF, 0x1E88E5FF,
                   0xE53935FF)
IN_CONTACT_RGBA = (46, 158, 79, 255)
IN_AIR_RGBA = (150, 150, 150, 255)
ESTIMATE_RGBA = (0, 170, 255, 255)      # everything the estimator believes: blue
FORCE_RGBA = (230, 60, 200, 255)        # estimated contact force, leg in contact
NORMAL_RGBA = (255, 200, 0, 255)
CONTACT_EST_RGBA = (0, 120, 215, 255)   # contact schedule lanes: estimate thin, truth wide
CONTACT_TRUTH_RGBA = (46, 158, 79, 150)  # the gait diagram's stance green
CONTACT_PLAN_RGBA = (235, 120, 0, 255)  # planned contact lane: orange
PLAN_BASE_RGBA = (235, 120, 0, 255)     # planned base trajectory (fresh plan)
PLAN_COM_RGBA = (150, 60, 220, 255)     # planned CoM trajectory (fresh plan)
PLAN_FORCE_RGBA = (235, 120, 0, 255)    # planned contact force, leg planned in contact
PLAN_REJECTED_RGBA = (220, 30, 30, 255)  # a rejected solve's fallback plan: red

#: How far the follow camera stays from the base [m]. Rerun's eye, tracking an entity,
#: orbits it at 1.5 times its bounding sphere's radius: FOLLOW holds the true base
#: position and two invisible points that make that sphere this size.
FOLLOW_DISTANCE_M = 1.7
#: Ghost box of the estimated base: the URDF's base collision box (0.58 x 0.14 x 0.18 m).
BASE_BOX_HALF_M = (0.29, 0.07, 0.09)
CONTACT_LANE = 0.8  # height of a leg's contact lane (leg i: i .. i + 0.8)
