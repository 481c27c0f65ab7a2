"""The pick scene of `sim-host/sim/src/env/pick/world.rs` rebuilt in MuJoCo: a speed anchor.

docs/reference/simulation.md §2.2a compares rapier's steps/s on the pick scene with MuJoCo's on the same
scene. This script builds that scene as MJCF, runs the scripted grasp episode on it, checks that
the grasp holds (slip and penetration, as the Rust pick tests report them) and times the
stepping. Run it through `run.sh`, which makes the venv and installs `requirements.txt`.

Scene (every number is the rapier world's; `PickPhysics` defaults are in
`sim-host/sim/src/env/pick/config.rs`, the rest in `world.rs` unless noted):

- timestep 1/120 s: `world::DT` = `robot::SUBSTEP_DT`; gravity (0, 0, -9.81): `PickWorld::new`.
- floor: fixed box, half extents (20, 20, 0.05), top at z = 0, mu 0.5 (`FLOOR_HALF`,
  `table_friction`).
- table: fixed box from the floor to its top, 0.6 deep (x) and 0.8 wide (y), near edge on x = 0,
  mu 0.5 (`Table::at_origin(0.6, 0.8, top)` in `tests/pick.rs` and `benches/sim_pick.rs`,
  `table_friction`); top 0.6 m for the timing (the bench's), 0.4 and 0.8 m checked too (the test's).
- cube: dynamic box, edge 0.075, 0.3 kg, mu 0.5, no restitution, resting at (0.2, 0, top + 0.0375)
  (`cube_size`, `cube_mass`, `cube_friction`; the test's and the bench's cube spot).
- palm: the `palm` box of `hsr::COLLISION` in hand_palm_link, half extents (0.0183, 0.03, 0.02395)
  at (0.0001, 0, -0.02395), mu 1.0, colliding with the cube only (`palm_box()`, `pad_friction`).
- pads: two dynamic boxes, half extents (0.019, 0.005, 0.02), 0.05 kg each, mu 1.0, centred at
  palm z 0.065 (`PAD_HALF`, `PAD_Z`, `pad_mass`, `pad_friction`).
- pad joints: prismatic along palm -y (left) and +y (right); the coordinate is the pad centre's
  offset from the palm axis, range [0.005, 0.0735] (`PrismaticJointBuilder`, `pad_target(0)`,
  `pad_target(max_opening())`).
- finger motors: position target `pad_target(width)`, k 2000 N/m, d 60 N s/m, force limited to
  10 N (`finger_stiffness`, `finger_damping`, `grip_force`).
- collision filter (the `STATIC`/`CUBE`/`PALM`/`PAD` groups): statics with cube and pads; cube
  with statics, palm and pads; palm with the cube; pads with statics and cube.
- friction: a pair takes the larger coefficient (`CoefficientCombineRule::Max` on cube, pads and
  palm; MuJoCo's default combination).

Where MuJoCo differs by necessity:

- The palm is a rapier kinematic body: infinite mass, and each step it moves from where it is to
  its commanded pose at the velocity that takes it there (`set_next_kinematic_position`). MuJoCo
  has no such body (a mocap body teleports with zero velocity, which breaks friction), so the palm
  rides on a gravity-compensated carrier with three world-aligned slide joints. `--carrier
  kinematic` (the default) is MuJoCo's way to prescribe a body's motion: a 10 t carrier whose
  joint positions and velocities are written before every step, to the last target and to
  (target - last target) / dt, exactly rapier's kinematic semantics. `--carrier pd` is the kind
  of carrier docs/reference/simulation.md §2.2a's MuJoCo anchor describes (slide joints with PD position
  actuators; the gains are this script's): a 10 kg carrier, kp 1e5 N/m, kv 2000 N s/m (critically
  damped at 100 rad/s), with velocity feedforward (`ctrl = q_ref + v_ref kv / kp`). Under
  `implicitfast` the constraint forces are solved for the explicit dynamics and the actuator
  damping is then integrated implicitly, so at a velocity step of the palm (start and end of the
  lift) the carrier and the cube leave the step with different velocities: about 4 mm of slip
  that the kinematic carrier does not have. The tracking error is reported; slip is measured in
  the palm's actual frame, as the Rust tests do.
- rapier emulates the HSR's one-motor finger linkage by splitting the force limit between the pads
  (`PickWorld::drive`, `centring_stiffness` 2000 N/m, `centring_damping` 30 N s/m), which keeps
  the mean squeeze at the grip force and pulls the pads back to symmetric. MuJoCo has the linkage
  itself: a joint equality `q_left = q_right`. Each pad keeps its own 10 N force-limited motor.
- Contact softness: rapier's 60 Hz contact natural frequency and 1 mm allowed error
  (`contact_hz`, `allowed_linear_error`, 4 solver iterations) have no MuJoCo counterpart. MuJoCo
  uses its default soft contacts here (solref 0.02 s / 1, solimp 0.9 0.95 0.001) and its default
  Newton solver. Settings follow docs/reference/simulation.md §2.2a's MuJoCo anchor: `implicitfast`, elliptic
  friction cone, impratio 10, condim 3 (sliding friction only, like rapier).

Episode (600 steps, 5 s): `grasp_lift_hold_carry` of `sim-host/sim/tests/pick.rs`. The palm has the
side-grasp orientation of `reach::posture(0.3, pi/2)` (palm z along world +x, palm y along
world -y, palm x up); the TCP (palm + 0.065 z) aims 0.015 m above the cube centre
(`reach::GRASP_HEIGHT`). The hand motor follows `robot::Hand` (first-order lag 0.05 s, 1 rad/s,
open 1.24 rad, close -0.798 rad) and the opening is `opening_width(q) = 0.14 sin q + 0.004388`.

1. approach: the TCP moves from 0.12 m in front of the grasp point (-x) onto it in 0.5 s,
   gripper open;
2. close: from 0.5 s, the gripper closes (the motor target runs past the cube's faces, so each
   pad squeezes with its 10 N limit);
3. lift: 0.2 m up during 2-3 s;
4. hold: 3-4 s;
5. carry: from 4 s, sideways (+y) accelerating at 1.6 m/s^2 up to 0.5 m/s.

Grasp check over hold and carry (t >= 3 s), with the measurements and bars of that test (run at
its table tops 0.4 and 0.8 m, and at the bench's 0.6 m): slip = largest displacement of the cube
centre in the palm frame from its value at 3 s (< 2 mm); deepest pad-cube contact penetration
(< 6 mm; the gap measure, (edge - smallest pad gap) / 2, is printed too); the paper's grasp
rule on both fingers (|F| > 0.5 N, angle(F, opening direction) <= 85 deg) on every step; every
finger force within 0.5-1.6 x the grip force and within 10 deg of its opening direction; the cube
centre above table top + 0.2 m at the end. The exit status is 1 if a bar is missed.

Timing (table top 0.6 m, the bench's), single thread (MuJoCo steps on the calling thread):

- `episode loop`: the 600-step episode, per step the precomputed commands written into `d`
  (carrier state or controls, finger targets) and one `mujoco.mj_step(m, d)`; the reset between
  episodes is not timed; total steps / total time per run.
- `held cube, C loop`: `mujoco.mj_step(m, d, nstep)`, no Python per step, from the state one step
  into the hold (cube squeezed in the air, constant commands), restarted every 120 steps (the
  hold's length; the kinematic carrier is not rewritten inside `mj_step`, and the cube's weight
  sinks it 0.2 mm in that time). The counterpart of `benches/sim_pick.rs`'s
  `rapier_world_step/held cube` (one `PickWorld::drive` + `step` of a held, lifted cube).

Each is repeated (`--repeats`); best and median steps/s are printed.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

# ----------------------------------------------------------------------------- rapier's numbers

DT = 1.0 / 120.0  # world::DT = robot::SUBSTEP_DT
GRAVITY = -9.81  # PickWorld::new
FLOOR_HALF = (20.0, 20.0, 0.05)  # world::FLOOR_HALF
TABLE_DEPTH, TABLE_WIDTH = 0.6, 0.8  # Table::at_origin(0.6, 0.8, top) in the pick tests and bench
CHECK_TOPS = (0.4, 0.8)  # table tops of tests/pick.rs scripted_grasp_lift_hold_carry_holds
BENCH_TOP = 0.6  # table top of benches/sim_pick.rs (the timed scene)
CUBE_SIZE = 0.075  # PickPhysics::cube_size
CUBE_MASS = 0.3  # PickPhysics::cube_mass
CUBE_XY = (0.2, 0.0)  # the pick tests' cube spot (0.2 m from the table's near edge)
CUBE_FRICTION = 0.5  # PickPhysics::cube_friction
PAD_FRICTION = 1.0  # PickPhysics::pad_friction (pads and palm)
TABLE_FRICTION = 0.5  # PickPhysics::table_friction (table and floor)
PAD_MASS = 0.05  # PickPhysics::pad_mass
GRIP_FORCE = 10.0  # PickPhysics::grip_force
FINGER_KP = 2000.0  # PickPhysics::finger_stiffness
FINGER_KV = 60.0  # PickPhysics::finger_damping
PAD_HALF = (0.019, 0.005, 0.02)  # world::PAD_HALF (palm frame)
PAD_Z = 0.065  # world::PAD_Z = the TCP along palm z
# palm_box(): hsr::COLLISION "palm" AABB min (-0.0064, -0.03, 0.0926), max (0.0302, 0.03, 0.1405)
# in wrist_roll_link, moved through hsr::HAND_PALM_ORIGIN (0.012, 0, 0.1405), rpy (0, 0, pi).
PALM_CENTRE = (0.0001, 0.0, -0.02395)
PALM_HALF = (0.0183, 0.03, 0.02395)
# Palm orientation of reach::posture(lift, pi/2): Ry(pi/2) * Rz(pi), (w, x, y, z).
PALM_QUAT = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))
PALM_R = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])  # columns: palm x, y, z

# robot::Hand and robot::opening_width (hsr.rs).
HAND_UPPER, HAND_LOWER = 1.24, -0.798  # hand_motor_joint limits = open / close targets
HAND_TAU, HAND_VMAX = 0.05, 1.0  # hsr::HAND_TAU, hsr::HAND_MOTOR_VELOCITY
FINGER_LENGTH, PAD_OFFSET = 0.07, 0.002194  # hsr::FINGER_LENGTH, hsr::PAD_OFFSET

# The episode (tests/pick.rs grasp_lift_hold_carry).
GRASP_HEIGHT = 0.015  # reach::GRASP_HEIGHT: TCP above the cube centre
PREGRASP = 0.12  # approach start, in front of the grasp point (m)
T_APPROACH = 0.5  # approach ends, close starts (s)
T_LIFT, LIFT, LIFT_TIME = 2.0, 0.2, 1.0  # lift 0.2 m over 2-3 s
T_CHECK = 3.0  # hold starts; slip reference
T_CARRY, CARRY_ACCEL, CARRY_SPEED = 4.0, 1.6, 0.5  # carry +y from 4 s
EPISODE_STEPS = 600

# The grasp rule (config::GraspRule defaults); the bars of tests/pick.rs (docs/reference/simulation.md §4 test 1).
MIN_FORCE, MAX_ANGLE_DEG = 0.5, 85.0
SLIP_BAR, PENETRATION_BAR = 0.002, 0.006  # m
FORCE_BAR = (0.5 * GRIP_FORCE, 1.6 * GRIP_FORCE)  # every finger force within (N)
ANGLE_BAR = 10.0  # every finger force within this of its opening direction (deg)

# MuJoCo-only: the carrier standing in for rapier's kinematic palm (see the module docstring).
KINEMATIC_MASS = 1.0e4  # --carrier kinematic: its state is written every step
PD_MASS = 10.0  # --carrier pd
CARRIER_KP = 1.0e5
CARRIER_KV = 2.0 * math.sqrt(CARRIER_KP * PD_MASS)  # critical damping

# Contact bits (contype = member, conaffinity = filter), world.rs's interaction groups.
STATIC, CUBE, PALM, PAD = 1, 2, 4, 8
FILTER = {STATIC: CUBE | PAD, CUBE: STATIC | PALM | PAD, PALM: CUBE, PAD: STATIC | CUBE}


def opening_width(q: float) -> float:
    """robot::opening_width."""
    return max(2.0 * FINGER_LENGTH * math.sin(q) + 2.0 * PAD_OFFSET, 0.0)


MAX_OPENING = opening_width(HAND_UPPER)  # world::max_opening() ~ 0.137


def pad_target(width: float) -> float:
    """world::pad_target: a pad centre's offset from the palm axis for the opening `width`."""
    return 0.5 * max(width, 0.0) + PAD_HALF[1]


def servo_step(q: float, target: float) -> float:
    """robot::arm::servo_step with the hand's parameters."""
    target = min(max(target, HAND_LOWER), HAND_UPPER)
    alpha = DT / HAND_TAU if HAND_TAU > DT else 1.0
    step = HAND_VMAX * DT
    dq = min(max((target - q) * alpha, -step), step)
    return min(max(q + dq, HAND_LOWER), HAND_UPPER)


def vec(v) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def groups(member: int) -> str:
    return f'contype="{member}" conaffinity="{FILTER[member]}"'


TCP_IN_WORLD = PALM_R @ np.array([0.0, 0.0, PAD_Z])  # palm origin -> TCP, world frame


class Layout:
    """Where things start for a table top `top` (m)."""

    def __init__(self, top: float):
        self.top = top
        self.cube_start = np.array([CUBE_XY[0], CUBE_XY[1], top + 0.5 * CUBE_SIZE])
        self.grasp = self.cube_start + np.array([0.0, 0.0, GRASP_HEIGHT])
        self.tcp_start = self.grasp - np.array([PREGRASP, 0.0, 0.0])
        self.palm_start = self.tcp_start - TCP_IN_WORLD


def scene_xml(lay: Layout, carrier: str = "kinematic") -> str:
    """The MJCF scene; see the module docstring for where each number comes from."""
    pd = carrier == "pd"
    carrier_actuators = (
        "".join(
            f'\n    <position name="carrier_{a}" joint="carrier_{a}"'
            f' kp="{CARRIER_KP}" kv="{CARRIER_KV}"/>'
            for a in "xyz"
        )
        if pd
        else ""
    )

    def mu(f: float) -> str:  # condim 3 uses the sliding coefficient only
        return f'friction="{f:g} 0 0"'

    h = 0.5 * CUBE_SIZE
    pad_l = pad_target(0.0), pad_target(MAX_OPENING)
    pads = []
    for name, axis in (("left", (0, -1, 0)), ("right", (0, 1, 0))):
        pads.append(f"""
          <body name="pad_{name}" pos="0 0 {PAD_Z}">
            <joint name="pad_{name}" type="slide" axis="{vec(axis)}" range="{vec(pad_l)}"/>
            <geom name="pad_{name}" type="box" size="{vec(PAD_HALF)}" mass="{PAD_MASS}"
                  {mu(PAD_FRICTION)} {groups(PAD)}/>
          </body>""")
    return f"""
<mujoco model="ramm pick anchor">
  <option timestep="{DT!r}" gravity="0 0 {GRAVITY}" integrator="implicitfast"
          cone="elliptic" impratio="10"/>
  <worldbody>
    <geom name="floor" type="box" pos="0 0 {-FLOOR_HALF[2]}" size="{vec(FLOOR_HALF)}"
          {mu(TABLE_FRICTION)} {groups(STATIC)}/>
    <geom name="table" type="box" pos="{0.5 * TABLE_DEPTH} 0 {0.5 * lay.top}"
          size="{0.5 * TABLE_DEPTH} {0.5 * TABLE_WIDTH} {0.5 * lay.top}"
          {mu(TABLE_FRICTION)} {groups(STATIC)}/>
    <body name="cube" pos="{vec(lay.cube_start)}">
      <freejoint name="cube"/>
      <geom name="cube" type="box" size="{h} {h} {h}" mass="{CUBE_MASS}"
            {mu(CUBE_FRICTION)} {groups(CUBE)}/>
    </body>
    <body name="carrier" pos="{vec(lay.palm_start)}" gravcomp="1">
      <inertial pos="0 0 0" mass="{PD_MASS if pd else KINEMATIC_MASS}" diaginertia="1 1 1"/>
      <joint name="carrier_x" type="slide" axis="1 0 0"/>
      <joint name="carrier_y" type="slide" axis="0 1 0"/>
      <joint name="carrier_z" type="slide" axis="0 0 1"/>
      <body name="palm" quat="{vec(PALM_QUAT)}">
        <geom name="palm" type="box" pos="{vec(PALM_CENTRE)}" size="{vec(PALM_HALF)}" mass="0"
              {mu(PAD_FRICTION)} {groups(PALM)}/>{"".join(pads)}
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="linkage" joint1="pad_left" joint2="pad_right" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>{carrier_actuators}
    <position name="pad_left" joint="pad_left" kp="{FINGER_KP}" kv="{FINGER_KV}"
              forcerange="{-GRIP_FORCE} {GRIP_FORCE}"/>
    <position name="pad_right" joint="pad_right" kp="{FINGER_KP}" kv="{FINGER_KV}"
              forcerange="{-GRIP_FORCE} {GRIP_FORCE}"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="{vec(lay.cube_start)} 1 0 0 0  0 0 0  {pad_l[1]} {pad_l[1]}"
         ctrl="{"0 0 0 " if pd else ""}{pad_l[1]} {pad_l[1]}"/>
  </keyframe>
</mujoco>
"""


class Episode:
    """The scripted episode as per-step commands (row k is written before step k).

    `palm_ref[k]`: where rapier's palm is after step k, the palm for the TCP at t = k dt.
    `carrier_q[k]`, `carrier_v[k]`: the kinematic carrier's joint state before step k (relative
    to the start), the last target and the velocity that reaches the next one in one step.
    `pd_ctrl[k]`: the PD carrier's actuator controls (target plus velocity feedforward).
    `fingers[k]`: both pads' motor target `pad_target(opening_width(q))` after the hand servo's
    substep, as the rapier tests drive `PickWorld`.
    """

    def __init__(self, lay: Layout):
        n = EPISODE_STEPS
        self.palm_ref = np.zeros((n, 3))
        self.fingers = np.zeros((n, 2))
        q, vy, y = HAND_UPPER, 0.0, 0.0
        start, grasp = lay.tcp_start, lay.grasp
        approach_v = (grasp - start) / T_APPROACH
        for k in range(n):
            t = k * DT
            tcp = start + approach_v * t if t < T_APPROACH else grasp.copy()
            if t >= T_LIFT:
                tcp[2] += LIFT * min((t - T_LIFT) / LIFT_TIME, 1.0)
            if t >= T_CARRY:
                vy = min(vy + CARRY_ACCEL * DT, CARRY_SPEED)
                y += vy * DT
            tcp[1] += y
            q = servo_step(q, HAND_UPPER if t < T_APPROACH else HAND_LOWER)
            self.palm_ref[k] = tcp - TCP_IN_WORLD
            self.fingers[k] = pad_target(min(opening_width(q), MAX_OPENING))
        before = np.vstack([lay.palm_start, self.palm_ref[:-1]])
        self.carrier_q = before - lay.palm_start
        self.carrier_v = (self.palm_ref - before) / DT
        self.pd_ctrl = np.hstack(
            [
                self.palm_ref - lay.palm_start + self.carrier_v * (CARRIER_KV / CARRIER_KP),
                self.fingers,
            ]
        )


class Driver:
    """Writes an episode's row k into `d`: the carrier state (kinematic) or controls (pd)."""

    def __init__(self, m, d, episode: Episode, carrier: str):
        if carrier == "kinematic":
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "carrier_x")
            qa, va = m.jnt_qposadr[j], m.jnt_dofadr[j]
            self.views = (d.qpos[qa : qa + 3], d.qvel[va : va + 3], d.ctrl)
            self.rows = list(
                zip(episode.carrier_q, episode.carrier_v, episode.fingers, strict=True)
            )
        else:
            self.views = (d.ctrl,)
            self.rows = [(c,) for c in episode.pd_ctrl]

    def apply(self, k: int):
        for view, value in zip(self.views, self.rows[k], strict=True):
            view[:] = value


class Ids:
    """Body and geom ids of the scene."""

    def __init__(self, m: mujoco.MjModel):
        def body(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)

        def geom(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)

        self.cube, self.palm = body("cube"), body("palm")
        self.pads = (body("pad_left"), body("pad_right"))
        self.cube_geom, self.table_geom = geom("cube"), geom("table")
        self.pad_geoms = (geom("pad_left"), geom("pad_right"))


def force_on(m, d, geom: int, other: int, buf: np.ndarray) -> tuple[np.ndarray, float]:
    """Total contact force on `geom` from `other` (world frame, N) and the deepest penetration.

    MuJoCo's contact frame has its normal from geom1 to geom2 and `mj_contactForce` gives the
    force on geom2, so the sign flips when `geom` is geom1 (world.rs does the same for rapier's
    `collider1`).
    """
    total, deepest = np.zeros(3), 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        pair = (c.geom1, c.geom2)
        if pair == (other, geom) or pair == (geom, other):
            mujoco.mj_contactForce(m, d, i, buf)
            f = c.frame.reshape(3, 3).T @ buf[:3]
            total += f if c.geom2 == geom else -f
            deepest = max(deepest, -c.dist)
    return total, deepest


class Scene:
    """A model and data for one table top and carrier mode, with the episode that drives it."""

    def __init__(self, top: float, carrier: str):
        self.lay = Layout(top)
        self.carrier = carrier
        self.xml = scene_xml(self.lay, carrier)
        self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(self.m)
        self.ids = Ids(self.m)
        self.episode = Episode(self.lay)
        self.driver = Driver(self.m, self.d, self.episode, carrier)


def check_grasp(sc: Scene) -> bool:
    """Runs the episode once with the measurements of tests/pick.rs and prints them; whether
    every bar of that test is met."""
    m, d, ids, lay, episode = sc.m, sc.d, sc.ids, sc.lay, sc.episode
    mujoco.mj_resetDataKeyframe(m, d, 0)
    buf = np.zeros(6)
    support, niter, ncon = [], [], []
    ref, slip, min_gap, track, penetration = None, 0.0, math.inf, 0.0, 0.0
    rule_ok = rule_n = 0
    forces, angles = [], []
    lifted = 0.0
    for k in range(EPISODE_STEPS):
        t = k * DT
        sc.driver.apply(k)
        mujoco.mj_step(m, d)
        niter.append(int(d.solver_niter[0]))
        ncon.append(d.ncon)
        # After mj_step, xpos/xmat and the contacts are those of the state the step started
        # from (as rapier's contact pairs after a step), so the palm's reference is step k's start.
        palm_p, palm_r = d.xpos[ids.palm], d.xmat[ids.palm].reshape(3, 3)
        track = max(track, float(np.linalg.norm(palm_p - lay.palm_start - episode.carrier_q[k])))
        if 0.1 <= t < T_APPROACH:
            support.append(force_on(m, d, ids.cube_geom, ids.table_geom, buf)[0][2])
        if t < T_CHECK:
            continue
        if k == round(T_CARRY / DT):
            lifted = d.xpos[ids.cube][2] - lay.cube_start[2]
        cp = palm_r.T @ (d.xpos[ids.cube] - palm_p)
        if ref is None:
            ref = cp.copy()
        slip = max(slip, float(np.linalg.norm(cp - ref)))
        left, right = d.xpos[ids.pads[0]], d.xpos[ids.pads[1]]
        min_gap = min(min_gap, float((right - left) @ palm_r[:, 1]) - 2.0 * PAD_HALF[1])
        ok = True
        for pad, axis in zip(ids.pad_geoms, (-palm_r[:, 1], palm_r[:, 1]), strict=True):
            f, pen = force_on(m, d, pad, ids.cube_geom, buf)
            penetration = max(penetration, pen)
            n = float(np.linalg.norm(f))
            ang = math.degrees(math.acos(min(max(f @ axis / n, -1.0), 1.0))) if n > 0 else 90.0
            forces.append(n)
            angles.append(ang)
            ok &= n > MIN_FORCE and ang <= MAX_ANGLE_DEG
        rule_n += 1
        rule_ok += ok
    final = d.xpos[ids.cube]
    bars = {
        "slip": slip < SLIP_BAR,
        "penetration": penetration < PENETRATION_BAR,
        "rule": rule_ok == rule_n,
        "force": FORCE_BAR[0] < min(forces) and max(forces) < FORCE_BAR[1],
        "angle": max(angles) < ANGLE_BAR,
        "lift": final[2] > lay.top + LIFT,
    }

    def row(label: str, value: str, bar: str = "", key: str = "") -> None:
        verdict = f"   {bar}: {'ok' if bars[key] else 'FAILS'}" if key else ""
        print(f"  {label:<32} {value}{verdict}")

    print(f"grasp check, table top {lay.top:g} m, carrier {sc.carrier} (hold + carry, t >= 3 s):")
    g = CUBE_MASS * -GRAVITY
    row("table under the resting cube", f"{statistics.mean(support):.3f} N up (m g = {g:.3f} N)")
    row("slip (cube in the palm frame)", f"{slip * 1e3:.2f} mm", "< 2 mm", "slip")
    row("deepest pad-cube penetration", f"{penetration * 1e3:.2f} mm", "< 6 mm", "penetration")
    row("penetration from the pad gap", f"{0.5 * (CUBE_SIZE - min_gap) * 1e3:.2f} mm")
    row("grasp rule true", f"{rule_ok}/{rule_n} steps", "every step", "rule")
    row(
        "finger forces",
        f"{min(forces):.2f}-{max(forces):.2f} N (mean {statistics.mean(forces):.2f})",
        f"within {FORCE_BAR[0]:g}-{FORCE_BAR[1]:g} N",
        "force",
    )
    row("force angle to opening", f"<= {max(angles):.1f} deg", f"< {ANGLE_BAR:g} deg", "angle")
    row("cube lifted by 4 s", f"{lifted * 1e3:.1f} mm (commanded {LIFT * 1e3:g})")
    row(
        "cube centre at the end",
        f"{vec(np.round(final, 4))}, carried {(final[1] - lay.cube_start[1]) * 1e3:.0f} mm in +y",
        f"z > top + {LIFT:g}",
        "lift",
    )
    row("palm tracking error", f"{track * 1e3:.2f} mm max")
    row(
        "solver iterations per step",
        f"mean {statistics.mean(niter):.2f}, max {max(niter)}; contacts per step "
        f"mean {statistics.mean(ncon):.1f}, max {max(ncon)}",
    )
    held = all(bars.values())
    missed = ", ".join(k for k, v in bars.items() if not v)
    print(
        "  => "
        + ("every bar of tests/pick.rs met" if held else f"misses tests/pick.rs on {missed}")
    )
    return held


def best_median(rates: list[float]) -> str:
    return (
        f"best {max(rates) / 1e3:.1f} k, median {statistics.median(rates) / 1e3:.1f} k "
        f"steps/s  [{', '.join(f'{r / 1e3:.1f}' for r in rates)}]"
    )


def time_episodes(m, d, driver: Driver, episodes: int) -> float:
    """Steps/s of `episodes` scripted episodes, the per-step writes and `mj_step` timed."""
    step, rows, elapsed = mujoco.mj_step, driver.rows, 0.0
    for _ in range(episodes):
        mujoco.mj_resetDataKeyframe(m, d, 0)
        if len(driver.views) == 3:
            qv, vv, cv = driver.views
            t0 = time.perf_counter()
            for q, v, c in rows:
                qv[:] = q
                vv[:] = v
                cv[:] = c
                step(m, d)
        else:
            (cv,) = driver.views
            t0 = time.perf_counter()
            for (c,) in rows:
                cv[:] = c
                step(m, d)
        elapsed += time.perf_counter() - t0
    return episodes * len(rows) / elapsed


def time_hold(m, d, held: mujoco.MjData, chunks: int, chunk: int) -> float:
    """Steps/s of `mujoco.mj_step(m, d, chunk)` from the held state, `chunks` times."""
    elapsed = 0.0
    for _ in range(chunks):
        mujoco.mj_copyData(d, m, held)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, chunk)
        elapsed += time.perf_counter() - t0
    return chunks * chunk / elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--carrier",
        choices=("kinematic", "pd"),
        default="kinematic",
        help="how the palm is moved (module docstring; default kinematic)",
    )
    ap.add_argument("--repeats", type=int, default=7, help="timed runs of each kind (default 7)")
    ap.add_argument(
        "--episodes",
        type=int,
        default=20,
        help=f"episodes ({EPISODE_STEPS} steps each) per timed run (default 20)",
    )
    ap.add_argument("--no-timing", action="store_true", help="only the grasp check")
    ap.add_argument(
        "--print-xml",
        action="store_true",
        help=f"print the MJCF of the timed scene (table top {BENCH_TOP:g} m) and exit",
    )
    args = ap.parse_args()

    timed = Scene(BENCH_TOP, args.carrier)
    if args.print_xml:
        print(timed.xml)
        return 0
    m = timed.m
    cpu = platform.processor()
    if os.path.exists("/proc/cpuinfo"):
        with open("/proc/cpuinfo") as f:
            cpu = next((x.split(":", 1)[1].strip() for x in f if x.startswith("model name")), cpu)
    print(
        f"mujoco {mujoco.__version__}, numpy {np.__version__}, python {platform.python_version()}"
    )
    print(
        f"cpu: {cpu}, {os.cpu_count()} logical cores; "
        f"load average {vec(np.round(os.getloadavg(), 2))}"
    )
    print(
        f"model: nq {m.nq}, nv {m.nv}, nu {m.nu}, ngeom {m.ngeom}, neq {m.neq}; "
        f"dt {m.opt.timestep:.6f} s, implicitfast, elliptic cone, impratio {m.opt.impratio:g}; "
        f"carrier {args.carrier}"
    )
    held = True
    for top in sorted({*CHECK_TOPS, BENCH_TOP}):
        print()
        held &= check_grasp(timed if top == BENCH_TOP else Scene(top, args.carrier))
    if args.no_timing:
        return 0 if held else 1

    # The state one step into the hold phase (row k_hold still has the lift's last velocity),
    # with the hold's commands, and the hold's length in steps.
    m, d, driver = timed.m, timed.d, timed.driver
    k_hold, k_carry = round(T_CHECK / DT) + 1, round(T_CARRY / DT)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for k in range(k_hold):
        driver.apply(k)
        mujoco.mj_step(m, d)
    driver.apply(k_hold)
    hold_state = mujoco.MjData(m)
    mujoco.mj_copyData(hold_state, m, d)
    chunk = k_carry - k_hold + 1
    steps = args.episodes * EPISODE_STEPS

    print()
    print(
        f"timing, table top {BENCH_TOP:g} m, single thread, "
        f"{args.repeats} runs of {steps} steps each:"
    )
    time_episodes(m, d, driver, 1)  # warm-up
    runs = [time_episodes(m, d, driver, args.episodes) for _ in range(args.repeats)]
    print(f"  episode loop ({args.episodes} episodes, Python per step)  {best_median(runs)}")
    runs = [time_hold(m, d, hold_state, steps // chunk, chunk) for _ in range(args.repeats)]
    print(f"  held cube, C loop ({steps // chunk} x mj_step nstep={chunk})  {best_median(runs)}")
    print(f"  load average after: {vec(np.round(os.getloadavg(), 2))}")
    return 0 if held else 1


if __name__ == "__main__":
    sys.exit(main())
