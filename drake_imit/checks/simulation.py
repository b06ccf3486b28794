"""Drake simulation check of a chosen reproduction: does the robot really do it?

One call of :func:`simulate_reproduction` builds a discrete ``MultibodyPlant``
of the robot's arms (the torso welded at its base pose), the table as a
collision box whose top face is z = 0 in W, and the dots as visual markers. An
``InverseDynamicsController`` (kp = 400 / s^2, kd = 40 / s, with the desired
acceleration fed forward) tracks a clamped cubic spline through the chosen
joint trajectory of the moving arm while the idle arm holds the rest posture.
The run lasts the motion's duration plus a settle time.

Contact model: point contact (the arm and table geometries are boxes without
hydroelastic properties) with Drake's default convex ``lagged`` discrete
approximation, which also enforces the joint limits as constraints. The URDF's
palm box is a coarse bound of the HOAP-2 hand, which tapers to the fingers:
with the hand tilted towards a dot its lower edge lies ~18 mm below a fingertip
at z = 0. So each hand gets a fingertip sphere (radius
:data:`FINGERTIP_RADIUS_M`, its far surface at the ``<arm>_hand`` frame) that
touches the table, and the hand's contact surface (the hand link and its parent,
the program's rule: :mod:`~drake_imit.robot.hand_contact`) is filtered against the
table only (it still collides with the torso and the other arm).

Checks (:class:`SimulationCheck`), each able to fail:

- final fingertip-to-dot distance;
- maximum joint tracking error (both arms, every plant step);
- joint limits: the commanded samples within the model's limits, and the
  simulated angles within them up to :data:`JOINT_LIMIT_TOLERANCE_RAD`;
- collision free: no arm-torso or arm-arm contact, in the simulation or in the
  commanded postures, and no penetration of the table deeper than
  :data:`TABLE_PENETRATION_TOLERANCE_M` (simulated or commanded). A fingertip
  touching the table top is the intended touch, not a collision;
- with a target dot: whether the hand touched the table within
  ``contact_radius_m`` of the dot centre.

Drake objects live only inside one call; the results are plain data.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.geometry import (
    QueryObject,
)
from pydrake.multibody.plant import (
    MultibodyPlant,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, MatrixGain, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_imit.checks.simulation_plant import (
    TABLE,
    TIME_STEP_S,
    TORSO,
    SimulatedRobot,
    actuation_inverse,
    add_robot_scene,
)
from drake_imit.io.scenario import BodySpec, TableScene
from drake_imit.reproduction.trajectory import JointTrajectory, exported_trajectory
from drake_imit.robot.description import RobotDescription
from drake_imit.robot.robot_model import ARMS
from drake_imit.util.errors import InputError

KP_PER_S2 = 400.0
"""Position gain of the inverse-dynamics controller, in 1/s^2."""


KD_PER_S = 40.0
"""Velocity gain (critical damping for KP_PER_S2), in 1/s."""


CONTACT_RECOVERY_S = 0.25
"""Time after an arm-table contact that still counts as in contact for
``max_free_tracking_error_rad``: five time constants of the critically damped tracking
(1 / sqrt(KP_PER_S2) = 50 ms), over which an error the contact left decays to
(1 + 5) exp(-5) = 4 %."""


TABLE_PENETRATION_TOLERANCE_M = 0.005
"""Deepest accepted table penetration (simulated or commanded), in metres."""


JOINT_LIMIT_TOLERANCE_RAD = 0.01
"""Accepted excursion of the *simulated* angles past a joint limit, in radians."""


COMMANDED_LIMIT_TOLERANCE_RAD = 1e-6
"""Accepted excursion of the *commanded* samples past a joint limit, in radians."""


CHECK_RATE_HZ = 20.0
"""Rate of the stored record when it is not meant for a replay, in Hz."""


REPLAY_RATE_HZ = 60.0
"""Rate of the stored record meant for a replay, in Hz."""


COMMAND_CHECK_RATE_HZ = 100.0
"""Rate at which the commanded postures are checked for penetration, in Hz."""


OTHER_ARM = "arm"


@dataclass(frozen=True)
class SimulationCheck:
    """The checks of one simulated reproduction (the ``simulation`` entry of results.json).

    Attributes
    ----------
    final_hand_dot_distance_m : float or None
        Fingertip-to-dot distance at the end of the settle time, in metres;
        None without a target dot.
    max_tracking_error_rad : float
        Largest |q - q_commanded| over both arms' joints and all steps, radians.
    max_free_tracking_error_rad : float
        The same over the steps at least :data:`CONTACT_RECOVERY_S` after any arm-table
        contact (the controller's own error: where the fingertip touches or slides on the
        table, the contact and its friction hold the arm back from postures commanded up
        to 2 mm into the table top).
    joint_limits_respected : bool
        Commanded samples within the limits and simulated angles within them
        up to :data:`JOINT_LIMIT_TOLERANCE_RAD`.
    collision_free : bool
        No arm-torso or arm-arm contact (simulated or commanded) and no table
        penetration deeper than :data:`TABLE_PENETRATION_TOLERANCE_M`.
    touched_table_near_dot : bool or None
        Whether a hand-table contact point came within the contact radius of
        the dot centre; None without a target dot.
    table_contact_distance_m : float or None
        Distance from the dot centre of the hand-table contact point closest
        to it, in metres; None without a target dot or without such contact.
    max_table_force_n : float
        Largest contact force between the arms and the table, in newtons.
    max_table_penetration_m : float
        Deepest simulated arm-table penetration, in metres.
    commanded_table_penetration_m : float
        Deepest penetration of the table by the arm geometry in the commanded
        postures, in metres.
    torso_contact : bool
        Any arm-torso contact, simulated or commanded.
    arm_arm_contact : bool
        Any contact between the two arms, simulated or commanded.
    wall_time_s : float
        Wall-clock time of the whole call (build, simulate, check), seconds.
    """

    final_hand_dot_distance_m: float | None
    max_tracking_error_rad: float
    max_free_tracking_error_rad: float
    joint_limits_respected: bool
    collision_free: bool
    touched_table_near_dot: bool | None
    table_contact_distance_m: float | None
    max_table_force_n: float
    max_table_penetration_m: float
    commanded_table_penetration_m: float
    torso_contact: bool
    arm_arm_contact: bool
    wall_time_s: float

    def as_dict(self) -> dict[str, Any]:
        """The ``simulation`` entry of results.json (JSON types; ``docs/design.md`` keys first)."""
        return {
            "final_hand_dot_distance_m": self.final_hand_dot_distance_m,
            "max_tracking_error_rad": self.max_tracking_error_rad,
            "max_free_tracking_error_rad": self.max_free_tracking_error_rad,
            "joint_limits_respected": self.joint_limits_respected,
            "collision_free": self.collision_free,
            "touched_table_near_dot": self.touched_table_near_dot,
            "table_contact_distance_m": self.table_contact_distance_m,
            "max_table_force_n": self.max_table_force_n,
            "max_table_penetration_m": self.max_table_penetration_m,
            "commanded_table_penetration_m": self.commanded_table_penetration_m,
            "torso_contact": self.torso_contact,
            "arm_arm_contact": self.arm_arm_contact,
            "wall_time_s": self.wall_time_s,
        }


@dataclass(frozen=True)
class ContactLog:
    """Every simulated contact pair at every step it was active (k rows).

    Attributes
    ----------
    time_s : array, shape (k,)
        Simulation time, in seconds from the motion's start.
    kind : tuple of str, length k
        ``"table"``, ``"torso"`` or ``"arm"`` (between the two arms).
    body_a, body_b : tuple of str, length k
        Body names; ``body_a`` is an arm body.
    point_W : array, shape (k, 3)
        Contact point in W, in metres.
    depth_m : array, shape (k,)
        Penetration depth, in metres.
    force_n : array, shape (k,)
        Magnitude of the contact force, in newtons.
    """

    time_s: NDArray[np.float64]
    kind: tuple[str, ...]
    body_a: tuple[str, ...]
    body_b: tuple[str, ...]
    point_W: NDArray[np.float64]
    depth_m: NDArray[np.float64]
    force_n: NDArray[np.float64]

    def of_kind(self, kind: str) -> NDArray[np.bool_]:
        """Mask, shape (k,), of the rows of one contact kind."""
        return np.array([k == kind for k in self.kind], dtype=bool)


@dataclass(frozen=True)
class SimulationRecord:
    """What the simulated robot did, sampled at the record rate (n frames).

    Attributes
    ----------
    arm : str
        The moving arm.
    time_s : array, shape (n,)
        Seconds from the motion's start.
    joint_angles : array, shape (n, 2, 4)
        Simulated anatomical angles, radians; [:, 0] left, [:, 1] right arm.
    commanded_angles : array, shape (n, 2, 4)
        Commanded anatomical angles, radians, same layout.
    hand_positions : array, shape (n, 2, 3)
        Simulated fingertip positions p_WH, metres; [:, 0] left, [:, 1] right.
    tracking_error_rad : array, shape (n,)
        Largest |q - q_commanded| over the 8 joints at each frame, radians.
    contacts : ContactLog
        All contact pairs of the run, at every plant step (:data:`TIME_STEP_S`).
    """

    arm: str
    time_s: NDArray[np.float64]
    joint_angles: NDArray[np.float64]
    commanded_angles: NDArray[np.float64]
    hand_positions: NDArray[np.float64]
    tracking_error_rad: NDArray[np.float64]
    contacts: ContactLog


# -- inputs -------------------------------------------------------------------
def _check_inputs(
    arm: str, time_s: ArrayLike, joint_angles: ArrayLike, target_dot_m: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
    if arm not in ARMS:
        raise InputError.at(None, "arm", arm, f"one of {ARMS}")
    t = np.asarray(time_s, dtype=float)
    Q = np.asarray(joint_angles, dtype=float)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError.at(None, "time_s", t.shape, "at least 2 strictly increasing finite times")
    if Q.shape != (len(t), 4) or not np.all(np.isfinite(Q)):
        raise InputError.at(None, "joint_angles", Q.shape, f"finite angles of shape ({len(t)}, 4)")
    dot = None
    if target_dot_m is not None:
        dot = np.asarray(target_dot_m, dtype=float)
        if dot.shape != (3,) or not np.all(np.isfinite(dot)):
            raise InputError.at(None, "target_dot_m", target_dot_m, "3 finite numbers in m")
    return t - t[0], Q, dot


def commanded_trajectory(
    time_s: NDArray[np.float64],
    q_plant: NDArray[np.float64],
    v_plant: NDArray[np.float64],
    settle_s: float,
) -> tuple[PiecewisePolynomial, PiecewisePolynomial]:
    """The reference of the controller: the cubic Hermite curve through the exported
    samples, then a hold for the settle time.

    Parameters
    ----------
    time_s : array, shape (T,)
        Strictly increasing, starting at 0, seconds.
    q_plant, v_plant : array, shape (T, nq)
        Plant positions (rad) and velocities (rad/s) at ``time_s``; velocities from
        ``trajectory.clamped_velocities`` make the curve the C2 spline with zero
        velocity at both ends.

    settle_s : float
        Hold time after the motion, seconds (>= 0).

    Returns
    -------
    position : PiecewisePolynomial
        q(t) through the samples with their velocities, constant during the hold.
    acceleration : PiecewisePolynomial
        q''(t) of the motion, zero during the hold (the feed-forward input).
    """
    samples = q_plant.T
    position = PiecewisePolynomial.CubicHermite(time_s, samples, v_plant.T)
    acceleration = position.derivative(2)
    if settle_s > 0:
        end = time_s[-1]
        hold_breaks = [end, end + settle_s]
        held = np.column_stack([samples[:, -1], samples[:, -1]])
        position.ConcatenateInTime(PiecewisePolynomial.FirstOrderHold(hold_breaks, held))
        acceleration.ConcatenateInTime(
            PiecewisePolynomial.ZeroOrderHold(hold_breaks, np.zeros_like(held))
        )
    return position, acceleration


# -- commanded-posture check --------------------------------------------------
def _penetrations(robot: SimulatedRobot, query: QueryObject) -> list[tuple[str, str, float]]:
    """(kind A, kind B, depth in m) of every penetrating geometry pair at the current q."""
    inspector = query.inspector()
    out = []
    for pair in query.ComputePointPairPenetration():
        kinds = []
        for gid in (pair.id_A, pair.id_B):
            body = robot.plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            kinds.append(robot.body_kind[int(body.index())])
        out.append((kinds[0], kinds[1], float(pair.depth)))
    return out


def _commanded_contacts(
    robot: SimulatedRobot, diagram: Diagram, q_cmd: NDArray[np.float64]
) -> tuple[float, bool, bool]:
    """Table depth (m), torso contact, arm-arm contact over commanded postures q_cmd (k, nq)."""
    context = diagram.CreateDefaultContext()
    plant_context = robot.plant.GetMyContextFromRoot(context)
    sg_context = robot.scene_graph.GetMyContextFromRoot(context)
    port = robot.scene_graph.get_query_output_port()
    table_depth, torso, arms = 0.0, False, False
    for q in q_cmd:
        robot.plant.SetPositions(plant_context, q)
        for a, b, depth in _penetrations(robot, port.Eval(sg_context)):
            kinds = {a, b}
            if TABLE in kinds:
                table_depth = max(table_depth, depth)
            elif TORSO in kinds:
                torso = True
            elif kinds == set(ARMS):
                arms = True
    return table_depth, torso, arms


# -- the simulation -----------------------------------------------------------
class _ContactMonitor:
    """Simulator monitor: logs the plant's point contacts after every step."""

    def __init__(self, robot: SimulatedRobot) -> None:
        self.robot = robot
        self.port = robot.plant.get_contact_results_output_port()
        self.rows: list[tuple[float, str, str, str, NDArray, float, float]] = []

    def __call__(self, root_context: Any) -> EventStatus:
        plant = self.robot.plant
        context = plant.GetMyContextFromRoot(root_context)
        results = self.port.Eval(context)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            ka, kb = self.robot.body_kind[int(a)], self.robot.body_kind[int(b)]
            if ka not in ARMS:  # body_a is an arm body
                a, b, ka, kb = b, a, kb, ka
            kind = TABLE if kb == TABLE else TORSO if kb == TORSO else OTHER_ARM
            self.rows.append(
                (
                    root_context.get_time(),
                    kind,
                    plant.get_body(a).name(),
                    plant.get_body(b).name(),
                    np.array(info.contact_point()),
                    float(info.point_pair().depth),
                    float(np.linalg.norm(info.contact_force())),
                )
            )
        return EventStatus.Succeeded()

    def log(self) -> ContactLog:
        rows = self.rows
        return ContactLog(
            time_s=np.array([r[0] for r in rows], dtype=float),
            kind=tuple(r[1] for r in rows),
            body_a=tuple(r[2] for r in rows),
            body_b=tuple(r[3] for r in rows),
            point_W=np.array([r[4] for r in rows], dtype=float).reshape(len(rows), 3),
            depth_m=np.array([r[5] for r in rows], dtype=float),
            force_n=np.array([r[6] for r in rows], dtype=float),
        )


def _hand_positions(robot: SimulatedRobot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Fingertip positions, shape (n, 2, 3), metres, for plant positions q (n, nq)."""
    context = robot.plant.CreateDefaultContext()
    out = np.empty((len(q), 2, 3))
    for k, qk in enumerate(q):
        robot.plant.SetPositions(context, qk)
        for i, arm in enumerate(ARMS):
            out[k, i] = robot.hand_frames[arm].CalcPoseInWorld(context).translation()
    return out


def _add_tracking_controller(
    builder: DiagramBuilder, plant: MultibodyPlant, position: Any, acceleration: Any
) -> Any:
    """Inverse-dynamics tracking of ``position`` (with its derivative) and ``acceleration``.

    The controller's generalised forces tau go to the plant as ``u = B^-1 tau``: a URDF's
    ``<transmission>`` elements make Drake's actuators in the file's order, so B is a
    permutation of the joints (the identity for the HOAP-2 URDF). The controller's own
    ``control`` port already maps tau to u; its generalised-force port is the one to
    map here. Returns the logger of the plant's state, one sample per plant step.
    """
    nq = plant.num_positions()
    kp, kd = np.full(nq, KP_PER_S2), np.full(nq, KD_PER_S)
    controller = builder.AddSystem(
        InverseDynamicsController(plant, kp, np.zeros(nq), kd, has_reference_acceleration=True)
    )
    desired_state = builder.AddSystem(TrajectorySource(position, output_derivative_order=1))
    desired_acceleration = builder.AddSystem(TrajectorySource(acceleration))
    builder.Connect(plant.get_state_output_port(), controller.get_input_port_estimated_state())
    builder.Connect(desired_state.get_output_port(), controller.get_input_port_desired_state())
    builder.Connect(
        desired_acceleration.get_output_port(),
        controller.get_input_port_desired_acceleration(),
    )
    B_inv = actuation_inverse(plant)
    if B_inv is None:
        builder.Connect(controller.get_output_port_control(), plant.get_actuation_input_port())
    else:
        gain = builder.AddSystem(MatrixGain(B_inv))
        builder.Connect(controller.get_output_port_generalized_force(), gain.get_input_port())
        builder.Connect(gain.get_output_port(), plant.get_actuation_input_port())
    return LogVectorOutput(plant.get_state_output_port(), builder, TIME_STEP_S)


def _simulate(
    diagram: Any, robot: SimulatedRobot, q_start: NDArray[np.float64], end_s: float
) -> tuple[Any, _ContactMonitor]:
    """Run the diagram from rest at ``q_start`` to ``end_s`` seconds, watching every contact.

    Returns the root context at the end and the contact monitor.
    """
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    robot.plant.SetPositions(robot.plant.GetMyMutableContextFromRoot(root), q_start)
    monitor = _ContactMonitor(robot)
    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(end_s)
    return root, monitor


def _distances_to_dot(
    robot: SimulatedRobot,
    arm: str,
    hands: NDArray[np.float64],
    contacts: ContactLog,
    dot: NDArray[np.float64],
) -> tuple[float, float | None]:
    """The final hand-dot distance and the closest hand-table contact to the dot, metres.

    ``hands`` (n, 2, 3) are the recorded fingertip positions; the second value
    is None when the moving hand never touched the table.
    """
    final_distance = float(np.linalg.norm(hands[-1, ARMS.index(arm)] - dot))
    plant = robot.plant
    hand_bodies = {b.name() for b in plant.GetBodiesWeldedTo(robot.hand_frames[arm].body())}
    table = contacts.of_kind(TABLE)
    at_hand = table & np.array([b in hand_bodies for b in contacts.body_a], dtype=bool)
    if not at_hand.any():
        return final_distance, None
    return final_distance, float(np.linalg.norm(contacts.point_W[at_hand] - dot, axis=1).min())


def _collisions(
    robot: SimulatedRobot, diagram: Diagram, position: Any, end_s: float, contacts: ContactLog
) -> dict[str, Any]:
    """The collision fields of :class:`SimulationCheck`, simulated and commanded.

    The commanded motion (``position``, up to ``end_s`` seconds) is checked at
    :data:`COMMAND_CHECK_RATE_HZ`; ``contacts`` are the simulation's.
    """
    t_check = np.arange(0.0, end_s + 1e-12, 1.0 / COMMAND_CHECK_RATE_HZ)
    cmd_depth, cmd_torso, cmd_arms = _commanded_contacts(
        robot, diagram, position.vector_values(np.append(t_check, end_s)).T
    )
    table = contacts.of_kind(TABLE)
    sim_depth = float(contacts.depth_m[table].max(initial=0.0))
    torso = cmd_torso or bool(contacts.of_kind(TORSO).any())
    arms = cmd_arms or bool(contacts.of_kind(OTHER_ARM).any())
    collision_free = (
        not torso and not arms and max(sim_depth, cmd_depth) <= TABLE_PENETRATION_TOLERANCE_M
    )
    return {
        "collision_free": bool(collision_free),
        "max_table_force_n": float(contacts.force_n[table].max(initial=0.0)),
        "max_table_penetration_m": sim_depth,
        "commanded_table_penetration_m": cmd_depth,
        "torso_contact": torso,
        "arm_arm_contact": arms,
    }


def _record(
    robot: SimulatedRobot,
    arm: str,
    rate_hz: float,
    log_t: NDArray[np.float64],
    log_q: NDArray[np.float64],
    q_cmd: NDArray[np.float64],
    error: NDArray[np.float64],
    contacts: ContactLog,
) -> SimulationRecord:
    """The run every plant step (``log_t`` (n,) s; plant positions (n, nq) simulated and
    commanded; tracking error (n,) rad) thinned to about ``rate_hz``, its last step kept."""
    stride = max(1, round(1.0 / (rate_hz * TIME_STEP_S)))
    frames = np.unique(np.append(np.arange(0, len(log_t), stride), len(log_t) - 1))
    return SimulationRecord(
        arm=arm,
        time_s=log_t[frames],
        joint_angles=robot.anatomical(log_q[frames]),
        commanded_angles=robot.anatomical(q_cmd[frames]),
        hand_positions=_hand_positions(robot, log_q[frames]),
        tracking_error_rad=error[frames],
        contacts=contacts,
    )


def _free_tracking_error(
    log_t: NDArray[np.float64], error: NDArray[np.float64], contacts: ContactLog
) -> float:
    """Largest tracking error (rad) at the plant steps (``log_t`` (n,) s, ``error`` (n,) rad)
    more than :data:`CONTACT_RECOVERY_S` after the last arm-table contact (the contact
    of a sliding fingertip comes and goes from step to step)."""
    touching = np.sort(contacts.time_s[contacts.of_kind("table")])
    if touching.size == 0:
        return float(error.max(initial=0.0))
    last = np.searchsorted(touching, log_t, side="right") - 1  # the last contact at or before
    since = np.where(last >= 0, log_t - touching[np.maximum(last, 0)], np.inf)
    return float(error[since > CONTACT_RECOVERY_S].max(initial=0.0))


def _check_settings(settle_s: float, contact_radius_m: float) -> None:
    if not (np.isfinite(settle_s) and settle_s >= 0):
        raise InputError.at(None, "settle_s", settle_s, "a settle time >= 0 in s")
    if not (np.isfinite(contact_radius_m) and contact_radius_m > 0):
        raise InputError.at(None, "contact_radius_m", contact_radius_m, "a radius > 0 in m")


def _within_limits(robot: SimulatedRobot, q_commanded: NDArray, q_simulated: NDArray) -> bool:
    """The commanded samples within the model's limits, the simulated angles nearly so."""
    return bool(
        np.all(q_commanded >= robot.lower - COMMANDED_LIMIT_TOLERANCE_RAD)
        and np.all(q_commanded <= robot.upper + COMMANDED_LIMIT_TOLERANCE_RAD)
        and np.all(q_simulated >= robot.lower - JOINT_LIMIT_TOLERANCE_RAD)
        and np.all(q_simulated <= robot.upper + JOINT_LIMIT_TOLERANCE_RAD)
    )


def simulate_reproduction(
    robot: BodySpec,
    scene: TableScene,
    arm: str,
    time_s: ArrayLike,
    joint_angles: ArrayLike,
    **options: Any,
) -> tuple[SimulationCheck, SimulationRecord]:
    """Simulate the robot tracking one reproduction of anatomical samples: their
    ``JointTrajectory`` export (``trajectory.exported_trajectory``), run by
    :func:`simulate_exported` (its keyword ``options``).

    Parameters
    ----------
    robot : BodySpec
        The robot's model, base pose, arms and rest posture (``Scenario.robot``).
    scene : TableScene
        The table and the dots (``Scenario.scene``).
    arm : {"left", "right"}
        The moving robot arm; the other one holds ``robot.rest_posture``.
    time_s : array, shape (T,)
        Strictly increasing sample times, seconds (shifted to start at 0).
    joint_angles : array, shape (T, 4)
        Anatomical angles of the moving arm at ``time_s``, radians. The
        simulation starts at rest at ``joint_angles[0]``.

    Raises
    ------
    InputError
        Malformed arrays or arm name, and those of :func:`simulate_exported`.
    """
    t, Q_arm, _ = _check_inputs(arm, time_s, joint_angles, None)
    return simulate_exported(
        robot, scene, arm, exported_trajectory(robot, arm, t, Q_arm), **options
    )


def simulate_exported(
    robot: BodySpec,
    scene: TableScene,
    arm: str,
    exported: JointTrajectory,
    *,
    target_dot_m: ArrayLike | None = None,
    settle_s: float = 0.5,
    contact_radius_m: float = 0.02,
    record_for_replay: bool = False,
    description: RobotDescription | None = None,
) -> tuple[SimulationCheck, SimulationRecord]:
    """Simulate the robot tracking an exported trajectory and check the result.

    The controller tracks the cubic Hermite curve through the export's positions
    and velocities (:func:`commanded_trajectory`), joint by URDF joint name: the
    samples that ``reproductions/*.joint_trajectory.json`` holds.

    Parameters
    ----------
    robot : BodySpec
        The robot's model, base pose, arms and rest posture (``Scenario.robot``).
    scene : TableScene
        The table and the dots (``Scenario.scene``).
    arm : {"left", "right"}
        The moving robot arm (the record's and the dot distance's).
    exported : JointTrajectory
        Both arms' URDF joints in time (``trajectory.exported_trajectory``); the
        simulation starts at rest at its first sample.
    target_dot_m : array, shape (3,), optional
        The dot the reach aims at, in W, metres.
    settle_s : float
        Time the final posture is held after the motion, seconds (>= 0).
    contact_radius_m : float
        A hand-table contact point within this distance of the dot centre
        counts as touching the dot, metres (> 0).
    record_for_replay : bool
        Store the record at :data:`REPLAY_RATE_HZ` instead of
        :data:`CHECK_RATE_HZ`.
    description : RobotDescription, optional
        See :func:`add_robot_scene`.

    Returns
    -------
    check : SimulationCheck
    record : SimulationRecord

    Raises
    ------
    InputError
        An arm name, dot, settle time or radius out of range.
    ModelError
        The robot model cannot be tracked (no invertible actuation matrix).
    """
    start = time.perf_counter()
    t = exported.time_s
    _, _, dot = _check_inputs(arm, t, np.zeros((len(t), 4)), target_dot_m)
    _check_settings(settle_s, contact_radius_m)

    builder = DiagramBuilder()
    plant_scene = add_robot_scene(builder, robot, scene, description)
    plant = plant_scene.plant
    q_samples, v_samples = plant_scene.plant_samples(exported)
    position, acceleration = commanded_trajectory(t, q_samples, v_samples, settle_s)
    state_log = _add_tracking_controller(builder, plant, position, acceleration)
    diagram = builder.Build()
    root, monitor = _simulate(diagram, plant_scene, q_samples[0], float(t[-1] + settle_s))

    log = state_log.FindLog(root)
    log_t = log.sample_times()
    log_q = log.data()[: plant.num_positions()].T  # (n_steps, nq)
    q_cmd = position.vector_values(log_t).T  # (n_steps, nq)
    error = np.abs(log_q - q_cmd).max(axis=1)
    limits_ok = _within_limits(plant_scene, q_samples, log_q)
    contacts = monitor.log()
    collisions = _collisions(plant_scene, diagram, position, float(t[-1]), contacts)

    rate = REPLAY_RATE_HZ if record_for_replay else CHECK_RATE_HZ
    record = _record(plant_scene, arm, rate, log_t, log_q, q_cmd, error, contacts)
    final_distance = touched = contact_distance = None
    if dot is not None:
        final_distance, contact_distance = _distances_to_dot(
            plant_scene, arm, record.hand_positions, contacts, dot
        )
        touched = contact_distance is not None and contact_distance <= contact_radius_m
    check = SimulationCheck(
        final_hand_dot_distance_m=final_distance,
        max_tracking_error_rad=float(error.max()),
        max_free_tracking_error_rad=_free_tracking_error(log_t, error, contacts),
        joint_limits_respected=limits_ok,
        touched_table_near_dot=touched,
        table_contact_distance_m=contact_distance,
        **collisions,
        wall_time_s=time.perf_counter() - start,
    )
    return check, record
