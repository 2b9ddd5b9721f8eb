"""PlantSim: heavy car-like robots simulated in PyBullet, no ROS.

Each robot: rear-wheel drive (the total drive torque split equally over the two rear
wheels, which roll at their own speeds as behind an open differential), front steering
through a 1-DOF rack integrated here and two knuckles driven to its Ackermann split,
rolling resistance as a wheel torque c_rr N r (smoothed near standstill), a load mass set
from a schedule every physics sub-step. Poses are those of the rear-axle centre.

The simulation is deterministic: a private DIRECT client, fixed time step, explicit
stepping; two runs with the same commands give bit-identical states. (``gui`` builds the
same world in PyBullet's window, for physics_gui.GuiMirror to show a DIRECT plant in.)
"""
from __future__ import annotations

import math
import numbers
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from formation_base.checks import finite_float
from .drive_modules import DriveGains, SpeedController, SteeringServo, saturate, tuned_gains
from .load_schedule import LoadSchedule, constant, piecewise, ramp
from formation_base.robot import RobotParams
from .robot_model import (FRONT_AXLE_JOINT, FRONT_STEER_JOINTS, FRONT_WHEEL_JOINTS, REAR_WHEEL_JOINTS,
                          SteeringRack, ackermann_wheel_angles, chassis_inertia_diagonal,
                          robot_urdf, rolling_resistance_torques)
from .terrain import (CanyonConfig, FrictionPatch, RoughTerrainConfig, WorldConfig,
                      build_world, friction_at, grid_height)

__all__ = ['PlantSim', 'RobotSpec', 'RobotState', 'WorldConfig', 'RoughTerrainConfig',
           'CanyonConfig', 'FrictionPatch', 'RobotParams', 'LoadSchedule', 'DriveGains',
           'constant', 'ramp', 'piecewise']

ACTUATORS = ('effort', 'drive')
GUI_WINDOW_SIZE = (1024, 768)   # [px] of the --gui window
SPAWN_CLEARANCE_M = 0.02   # robots are dropped from this height above the surface



@dataclass(frozen=True)
class RobotSpec:
    """One robot: name, initial rear-axle pose (x [m], y [m], yaw [rad]), actuator
    interface ('effort': torques; 'drive': setpoints for its own drive modules)."""

    name: str
    initial_pose: tuple
    actuator: str = 'effort'
    params: RobotParams = field(default_factory=RobotParams)
    load: LoadSchedule = field(default_factory=constant)
    drive_gains: DriveGains | None = None   # None: tuned for params.nominal_load_kg

    def validate(self, index: int = 0) -> None:
        where = f'robots[{index}]'
        if not isinstance(self.name, str) or not self.name or '/' in self.name or ' ' in self.name:
            raise ValueError(f'{where}.name must be a non-empty string without "/" or spaces, '
                             f'got {self.name!r}')
        where = f'robot {self.name!r}'
        try:
            pose = tuple(self.initial_pose)
        except TypeError:
            raise ValueError(f'{where}: initial_pose must be (x, y, yaw), got {self.initial_pose!r}') from None
        if len(pose) != 3:
            raise ValueError(f'{where}: initial_pose must be (x, y, yaw), got {self.initial_pose!r}')
        for label, value in zip(('x', 'y', 'yaw'), pose):
            finite_float(f'{where}: initial_pose.{label}', value)
        if self.actuator not in ACTUATORS:
            raise ValueError(f'{where}: actuator must be one of {ACTUATORS}, got {self.actuator!r}')
        if not isinstance(self.params, RobotParams):
            raise ValueError(f'{where}: params must be a RobotParams, got {self.params!r}')
        self.params.validate()
        if not isinstance(self.load, LoadSchedule):
            raise ValueError(f'{where}: load must be a LoadSchedule, got {self.load!r}')
        self.load.validate()
        if self.drive_gains is not None:
            if not isinstance(self.drive_gains, DriveGains):
                raise ValueError(f'{where}: drive_gains must be DriveGains or None, got {self.drive_gains!r}')
            self.drive_gains.validate()


def effort_command(spec: RobotSpec, drive_torque, steering_torque) -> tuple:
    """(drive [N m], steering [N m]) of a set_effort for robot ``spec``, as floats;
    ValueError if a value is not finite or the robot has not actuator 'effort'."""
    drive = finite_float(f'{spec.name}: drive_torque [N m]', drive_torque)
    steer = finite_float(f'{spec.name}: steering_torque [N m]', steering_torque)
    if spec.actuator != 'effort':
        raise ValueError(f'robot {spec.name!r} has actuator {spec.actuator!r}; '
                         "set_effort needs actuator 'effort'")
    return drive, steer


def drive_command(spec: RobotSpec, speed, steering_angle) -> tuple:
    """(speed [m/s], steering angle [rad]) of a set_drive for robot ``spec``, as floats;
    ValueError if a value is not finite or the robot has not actuator 'drive'."""
    v = finite_float(f'{spec.name}: speed [m/s]', speed)
    phi = finite_float(f'{spec.name}: steering_angle [rad]', steering_angle)
    if spec.actuator != 'drive':
        raise ValueError(f'robot {spec.name!r} has actuator {spec.actuator!r}; '
                         "set_drive needs actuator 'drive'")
    return v, phi


def checked_plant_arguments(world, robots, control_period, physics_substeps) -> tuple:
    """(control period [s], [RobotSpec]) of a plant's arguments; ValueError naming the
    first bad one (PlantSim's and SplitPlantSim's checks)."""
    if not isinstance(world, WorldConfig):
        raise ValueError(f'world must be a WorldConfig, got {world!r}')
    world.validate()
    period = finite_float('control_period', control_period)
    if period <= 0.0 or period > 1.0:
        raise ValueError(f'control_period must be in (0, 1] s, got {control_period!r}')
    if isinstance(physics_substeps, bool) or not isinstance(physics_substeps, numbers.Integral) \
            or not 1 <= physics_substeps <= 1000:
        raise ValueError(f'physics_substeps must be an integer in [1, 1000], got {physics_substeps!r}')
    robots = list(robots)
    if not robots:
        raise ValueError('robots must name at least one RobotSpec')
    for i, spec in enumerate(robots):
        if not isinstance(spec, RobotSpec):
            raise ValueError(f'robots[{i}] must be a RobotSpec, got {spec!r}')
        spec.validate(i)
    names = [spec.name for spec in robots]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f'robot names must be unique, repeated: {duplicates}')
    return period, robots


@dataclass(frozen=True)
class RobotState:
    """State of one robot at PlantSim.time. Pose and speeds are of the rear-axle centre."""

    x: float                 # [m] world frame
    y: float                 # [m]
    z: float                 # [m]
    roll: float              # [rad]
    pitch: float             # [rad]
    yaw: float               # [rad]
    v: float                 # [m/s] forward speed of the rear-axle centre (body x)
    yaw_rate: float          # [rad/s] body-frame z angular rate
    lateral_speed: float     # [m/s] body-y speed of the rear-axle centre
    wheel_angle: float       # [rad] mean rear-wheel angle
    wheel_speed: float       # [rad/s] mean rear-wheel angular speed
    steering_angle: float    # [rad] bicycle-equivalent rack angle phi
    steering_rate: float     # [rad/s]
    drive_torque: float      # [N m] applied total drive torque (both rear wheels; braking:
                             # the rear brakes' torque)
    steering_torque: float   # [N m] applied steering torque
    load_mass: float         # [kg]
    total_mass: float        # [kg] robot + load
    actuator: str            # 'effort' | 'drive' | 'brake' (the mode in force)


class _Robot:
    """Book-keeping of one robot inside PlantSim."""

    def __init__(self, spec: RobotSpec, body: int, joints: dict):
        prm = spec.params
        self.spec, self.params, self.body = spec, prm, body
        self.rear = [joints[n] for n in REAR_WHEEL_JOINTS]
        self.steer = [joints[n] for n in FRONT_STEER_JOINTS]
        self.front = [joints[n] for n in FRONT_WHEEL_JOINTS]
        self.wheels = self.rear + self.front
        self.axle_roll = joints[FRONT_AXLE_JOINT]
        self.wheel_index = {link: i for i, link in enumerate(self.wheels)}
        self.knuckle_targets = None       # last POSITION_CONTROL targets sent (they persist)
        self.rack = SteeringRack(prm.steering_inertia_kg_m2, prm.steering_damping_nms_per_rad,
                                 prm.max_steering_angle_rad)
        gains = spec.drive_gains or tuned_gains(
            prm.effective_translational_mass_kg(prm.nominal_load_kg), prm.wheel_radius_m,
            prm.steering_inertia_kg_m2, prm.steering_damping_nms_per_rad)
        self.gains = gains
        self.speed_pi = SpeedController(gains.speed_kp, gains.speed_ki, prm.max_drive_torque_nm)
        self.servo = SteeringServo(gains.steer_kp, gains.steer_kd, prm.max_steering_torque_nm,
                                   prm.max_steering_angle_rad)
        self.mode = spec.actuator
        self.effort = (0.0, 0.0)          # commanded (drive [N m], steering [N m]), saturated
        self.setpoint = (0.0, 0.0)        # commanded (speed [m/s], steering angle [rad])
        self.applied = (0.0, 0.0)         # applied in the last sub-step
        self.load_kg = None               # load currently set in PyBullet
        self.brakes_on = False            # wheel velocity motors holding the wheels
        self.wheel_friction = [prm.tyre_friction] * 4
        self.normal_force_n = [0.0] * 4


class ClosedOnExit:
    """``with`` closes it, and so does garbage collection: a plant holds a physics client
    (and SplitPlantSim worker processes) that must not outlive it."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors: np.cross's own products and differences in its order (so
    the same bits), without its axis handling: 2.6 us a call instead of 47 (2026-12-23)."""
    return np.array((a[1] * b[2] - a[2] * b[1],
                     a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]))


class PlantSim(ClosedOnExit):
    """Robots in a PyBullet world, stepped one control period at a time."""

    def __init__(self, world: WorldConfig, robots: list, control_period: float = 0.025,
                 physics_substeps: int = 6, gui: bool = False):
        self._client = None
        self._tmpdir = None
        period, robots = checked_plant_arguments(world, robots, control_period, physics_substeps)
        names = [spec.name for spec in robots]

        self.world = world
        self.control_period = period
        self.physics_substeps = int(physics_substeps)
        self.physics_dt = period / self.physics_substeps
        self.robot_names = names
        self._steps = 0
        self._robots = {}
        # gui: in PyBullet's own window. The plant's physics never runs there (every API
        # call waits for the window's thread: ~25x slower); GuiMirror shows a DIRECT
        # plant's poses in such a world, which is built and settled but never stepped.
        self.gui = bool(gui)
        self._client = (p.connect(p.GUI, options='--width=%d --height=%d' % GUI_WINDOW_SIZE)
                        if self.gui else p.connect(p.DIRECT))
        if self._client < 0:
            self._client = None
            raise RuntimeError('PyBullet could not open its GUI window (no display?)')
        try:
            if self.gui:
                for flag in (p.COV_ENABLE_GUI, p.COV_ENABLE_KEYBOARD_SHORTCUTS,
                             p.COV_ENABLE_RENDERING):
                    p.configureDebugVisualizer(flag, 0, physicsClientId=self._client)
            self._tmpdir = tempfile.TemporaryDirectory(prefix='plant_urdf_')
            cid = self._client
            p.resetSimulation(physicsClientId=cid)
            p.setPhysicsEngineParameter(fixedTimeStep=self.physics_dt, numSubSteps=0,
                                        deterministicOverlappingPairs=1, physicsClientId=cid)
            p.setRealTimeSimulation(0, physicsClientId=cid)
            rough = world.has_heightfield()
            if rough:
                p.setPhysicsEngineParameter(numSolverIterations=world.rough.solver_iterations,
                                            enableConeFriction=int(world.rough.cone_friction),
                                            solverResidualThreshold=world.rough.solver_residual,
                                            physicsClientId=cid)
            self._sphere_wheels = rough and world.rough.sphere_wheels
            self._bodies = build_world(cid, world)
            self._ground_ids = frozenset(self._bodies.ground)
            for spec in robots:
                self._robots[spec.name] = self._spawn(spec)
            self._robot_of_body = {r.body: r for r in self._robots.values()}
            self._check_spawn_overlaps()
            self._settle(world.settle_time_s)
            if self.gui:
                p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1,
                                           physicsClientId=self._client)
        except BaseException:
            self.close()
            raise

    # ----------------------------------------------------------------- construction
    def _spawn(self, spec: RobotSpec) -> _Robot:
        cid, prm = self._client, spec.params
        path = os.path.join(self._tmpdir.name, f'{spec.name}.urdf')
        with open(path, 'w') as handle:
            handle.write(robot_urdf(prm, spec.name, self._sphere_wheels))
        x, y, yaw = (float(v) for v in spec.initial_pose)
        ax, _, az = prm.rear_axle_in_chassis()
        c, s = math.cos(yaw), math.sin(yaw)
        # Ground under the four wheels (and the chassis ends) decides the drop height.
        probes = []
        for dx in (-prm.wheel_radius_m, 0.0, prm.wheel_radius_m):
            for along in (0.0, prm.wheelbase_m):
                for side in (-0.5 * prm.track_m, 0.5 * prm.track_m):
                    u = along + dx
                    probes.append((x + c * u - s * side, y + s * u + c * side))
        ground = max(self._ground_height(px, py) for px, py in probes)
        axle_z = ground + prm.wheel_radius_m + SPAWN_CLEARANCE_M
        com = (x - c * ax, y - s * ax, axle_z - az)
        body = p.loadURDF(path, com, p.getQuaternionFromEuler([0.0, 0.0, yaw]),
                          flags=p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER,
                          physicsClientId=cid)
        joints = {}
        for j in range(p.getNumJoints(body, physicsClientId=cid)):
            info = p.getJointInfo(body, j, physicsClientId=cid)
            joints[info[1].decode()] = j
        robot = _Robot(spec, body, joints)
        for link in [-1] + list(range(p.getNumJoints(body, physicsClientId=cid))):
            p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                             physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=prm.chassis_friction, physicsClientId=cid)
        for link in robot.wheels:
            p.changeDynamics(body, link, lateralFriction=prm.tyre_friction, rollingFriction=0.0,
                             spinningFriction=0.0, physicsClientId=cid)
        # Wheels are torque driven and the front axle pivots freely: switch their default
        # velocity motors off (NOTES).
        free = robot.wheels + [robot.axle_roll]
        p.setJointMotorControlArray(body, free, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * len(free), forces=[0.0] * len(free),
                                    physicsClientId=cid)
        self._apply_load(robot, 0.0)
        return robot

    def _ground_height(self, x_m: float, y_m: float) -> float:
        """Ground height [m] at (x, y) from the terrain itself (walls and robots ignored)."""
        grid = self._bodies.height_grid
        if grid is None:
            return 0.0
        return grid_height(self.world.rough, grid, x_m, y_m)

    def _check_spawn_overlaps(self) -> None:
        """ValueError naming the robots (or the wall) a spawned robot overlaps."""
        cid = self._client
        robots = list(self._robots.values())
        for i, a in enumerate(robots):
            for b in robots[i + 1:]:
                if p.getClosestPoints(a.body, b.body, 0.0, physicsClientId=cid):
                    raise ValueError(f'robots {a.spec.name!r} and {b.spec.name!r} overlap at their '
                                     f'initial poses {a.spec.initial_pose} and {b.spec.initial_pose}')
            for wall in self._bodies.walls:
                if p.getClosestPoints(a.body, wall, 0.0, physicsClientId=cid):
                    raise ValueError(f'robot {a.spec.name!r} overlaps a canyon wall at its initial '
                                     f'pose {a.spec.initial_pose}')

    def _settle(self, duration_s: float) -> None:
        """Let the dropped robots come to rest (braked) before t = 0."""
        steps = int(round(duration_s / self.physics_dt))
        saved = {name: r.mode for name, r in self._robots.items()}
        for r in self._robots.values():
            r.mode = 'brake'
        for _ in range(steps):
            self._substep(0.0)
        for name, r in self._robots.items():
            r.mode = saved[name]
            r.speed_pi.reset()
            r.applied = (0.0, 0.0)
            self._set_brakes(r, False)

    # ----------------------------------------------------------------- commands
    def _robot(self, name) -> _Robot:
        robot = self._robots.get(name) if isinstance(name, str) else None
        if robot is None:
            raise ValueError(f'unknown robot {name!r}; robots are {self.robot_names}')
        return robot

    def _require_open(self) -> None:
        if self._client is None:
            raise ValueError('PlantSim is closed')

    def set_effort(self, name: str, drive_torque: float, steering_torque: float) -> None:
        """Torques for an 'effort' robot: total drive [N m] (split over the rear wheels)
        and steering [N m]; saturated at the robot's limits, held until replaced."""
        self._require_open()
        robot = self._robot(name)
        drive, steer = effort_command(robot.spec, drive_torque, steering_torque)
        prm = robot.params
        robot.effort = (saturate(drive, prm.max_drive_torque_nm),
                        saturate(steer, prm.max_steering_torque_nm))
        robot.mode = 'effort'

    def set_drive(self, name: str, speed: float, steering_angle: float) -> None:
        """Setpoints for a 'drive' robot's own modules: rear-wheel speed [m/s] and steering
        angle [rad] (clipped to the steering limit); held until replaced."""
        self._require_open()
        robot = self._robot(name)
        v, phi = drive_command(robot.spec, speed, steering_angle)
        if robot.mode == 'brake':
            robot.speed_pi.reset()
        robot.setpoint = (v, saturate(phi, robot.params.max_steering_angle_rad))
        robot.mode = 'drive'

    def brake(self, name: str) -> None:
        """Stop a robot (watchdog): friction brakes on all four wheels (each a zero-speed
        velocity motor limited to max_brake_torque_nm / 4, so the robot decelerates within
        the tyres' grip and then stands still, on slopes too), steering held where it is,
        until the next set_* command."""
        self._require_open()
        robot = self._robot(name)
        robot.mode = 'brake'

    # ----------------------------------------------------------------- stepping
    @property
    def time(self) -> float:
        """Simulation time [s] of the current state."""
        return self._steps * self.control_period

    def step(self) -> None:
        """Advance exactly one control period (``physics_substeps`` physics steps)."""
        self._require_open()
        t0 = self.time
        for k in range(self.physics_substeps):
            self._substep(t0 + k * self.physics_dt)
        self._steps += 1

    def _substep(self, t_s: float) -> None:
        cid, dt = self._client, self.physics_dt
        self._read_contacts()
        for robot in self._robots.values():
            self._apply_load(robot, t_s)
            states = p.getJointStates(robot.body, robot.wheels, physicsClientId=cid)
            omegas = [s[1] for s in states]
            prm = robot.params
            wheel_speed_m_s = 0.5 * (omegas[0] + omegas[1]) * prm.wheel_radius_m
            drive, steer = self._actuator_torques(robot, wheel_speed_m_s, dt)
            self._set_brakes(robot, robot.mode == 'brake')
            robot.applied = (drive, steer)
            robot.rack.advance(steer, dt)
            targets = ackermann_wheel_angles(robot.rack.angle_rad, prm.wheelbase_m, prm.track_m)
            if targets != robot.knuckle_targets:      # position motors persist between steps
                p.setJointMotorControlArray(robot.body, robot.steer, p.POSITION_CONTROL,
                                            targetPositions=list(targets),
                                            forces=[prm.knuckle_max_force_nm] * 2,
                                            physicsClientId=cid)
                robot.knuckle_targets = targets
            if robot.brakes_on:
                continue
            torques = rolling_resistance_torques(prm, robot.normal_force_n, omegas)
            torques[0] += 0.5 * drive
            torques[1] += 0.5 * drive
            p.setJointMotorControlArray(robot.body, robot.wheels, p.TORQUE_CONTROL,
                                        forces=torques, physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)

    def _actuator_torques(self, robot: _Robot, wheel_speed_m_s: float, dt: float) -> tuple:
        """(drive [N m], steering [N m]) to apply in this sub-step, saturated."""
        rack = robot.rack
        if robot.mode == 'effort':
            return robot.effort
        if robot.mode == 'drive':
            speed_ref, angle_ref = robot.setpoint
            drive = robot.speed_pi.update(speed_ref, wheel_speed_m_s, dt)
            steer = robot.servo.update(angle_ref, rack.angle_rad, rack.rate_rad_s)
            return drive, steer
        # brake: the wheel brakes act (see _set_brakes), the steering holds where it is
        steer = robot.servo.update(rack.angle_rad, rack.angle_rad, rack.rate_rad_s)
        return 0.0, steer

    def _set_brakes(self, robot: _Robot, on: bool) -> None:
        """Switch the friction brakes: zero-speed velocity motors with a torque limit on all
        wheels, or those motors off again (force 0) for torque control."""
        if on == robot.brakes_on:
            return
        limit = 0.25 * robot.params.max_brake_torque_nm if on else 0.0
        p.setJointMotorControlArray(robot.body, robot.wheels, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * 4, forces=[limit] * 4,
                                    physicsClientId=self._client)
        robot.brakes_on = on

    def _read_contacts(self) -> None:
        """Normal force [N] on each wheel of every robot from the last step's ground
        contacts; switch each wheel's friction to the patch it stands on.

        One query for the whole world, not one a robot (10 robots: 58 against 80 us a
        sub-step, 2026-12-24). PyBullet lists a body's contacts in the world's order
        either way, so each wheel's sum has the same terms in the same order: the states
        of flat and rough worlds stayed the same to the last bit."""
        ground, robots = self._ground_ids, self._robot_of_body
        forces = {body: [0.0] * 4 for body in robots}
        positions = {body: [None] * 4 for body in robots}
        for c in p.getContactPoints(physicsClientId=self._client):
            if c[1] in robots and c[2] in ground:      # (robot, ground): the robot is A
                body, link, position = c[1], c[3], c[5]
            elif c[2] in robots and c[1] in ground:    # (ground, robot): not seen so far
                body, link, position = c[2], c[4], c[6]
            else:
                continue
            i = robots[body].wheel_index.get(link)
            if i is not None:
                forces[body][i] += c[9]
                positions[body][i] = position
        for body, robot in robots.items():
            robot.normal_force_n = forces[body]
            if self.world.friction_patches:
                self._follow_friction_patches(robot, positions[body])

    def _follow_friction_patches(self, robot: _Robot, positions: list) -> None:
        """Each wheel's friction that of the patch under its contact point [m] (None: not
        on the ground); changed in PyBullet only where it differs."""
        for i, pos in enumerate(positions):
            if pos is None:
                continue
            mu = friction_at(self.world.friction_patches, pos[0], pos[1],
                             robot.params.tyre_friction)
            if mu != robot.wheel_friction[i]:
                p.changeDynamics(robot.body, robot.wheels[i], lateralFriction=mu,
                                 physicsClientId=self._client)
                robot.wheel_friction[i] = mu

    def _apply_load(self, robot: _Robot, t_s: float) -> None:
        """Set chassis mass and inertia for the scheduled load (only when it changed)."""
        load = robot.spec.load.mass_at(t_s)
        if load == robot.load_kg:
            return
        prm = robot.params
        p.changeDynamics(robot.body, -1, mass=prm.chassis_mass_kg + load,
                         physicsClientId=self._client)
        # changeDynamics(mass=) recomputes inertia from the collision shape: set ours after.
        p.changeDynamics(robot.body, -1, localInertiaDiagonal=list(chassis_inertia_diagonal(prm, load)),
                         physicsClientId=self._client)
        robot.load_kg = load

    # ----------------------------------------------------------------- queries
    def state(self, name: str) -> RobotState:
        """State of robot ``name`` at ``self.time``."""
        self._require_open()
        robot = self._robot(name)
        cid, prm = self._client, robot.params
        pos, orn = p.getBasePositionAndOrientation(robot.body, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(robot.body, physicsClientId=cid)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        offset = rot @ np.array(prm.rear_axle_in_chassis())
        axle = np.array(pos) + offset
        axle_vel = np.array(lin) + _cross(ang, offset)
        body_vel = rot.T @ axle_vel
        body_ang = rot.T @ np.array(ang)
        roll, pitch, yaw = p.getEulerFromQuaternion(orn)
        rear = p.getJointStates(robot.body, robot.rear, physicsClientId=cid)
        drive = robot.applied[0]
        if robot.brakes_on:     # the brakes' torque on the rear wheels in the last step
            drive = rear[0][3] + rear[1][3]
        return RobotState(
            x=float(axle[0]), y=float(axle[1]), z=float(axle[2]),
            roll=float(roll), pitch=float(pitch), yaw=float(yaw),
            v=float(body_vel[0]), yaw_rate=float(body_ang[2]), lateral_speed=float(body_vel[1]),
            wheel_angle=0.5 * (rear[0][0] + rear[1][0]),
            wheel_speed=0.5 * (rear[0][1] + rear[1][1]),
            steering_angle=robot.rack.angle_rad, steering_rate=robot.rack.rate_rad_s,
            drive_torque=float(drive), steering_torque=float(robot.applied[1]),
            load_mass=float(robot.load_kg), total_mass=float(prm.total_mass_kg(robot.load_kg)),
            actuator=robot.mode)

    def wheel_normal_forces(self, name: str) -> tuple:
        """Ground normal force [N] on each wheel (rear left, rear right, front left,
        front right) in the last physics step."""
        self._require_open()
        return tuple(self._robot(name).normal_force_n)

    def drive_gains(self, name: str) -> DriveGains:
        """The gains of robot ``name``'s own drive modules (in force with actuator drive)."""
        return self._robot(name).gains

    def pose_snapshot(self, name: str) -> tuple:
        """(base position, base orientation, every joint's position) of robot ``name``:
        what a view needs to draw it (GuiMirror); reads only."""
        self._require_open()
        robot, cid = self._robot(name), self._client
        pos, orn = p.getBasePositionAndOrientation(robot.body, physicsClientId=cid)
        movable = self._movable_joints(robot)
        joints = tuple(j[0] for j in p.getJointStates(robot.body, movable, physicsClientId=cid))
        return pos, orn, joints

    def _movable_joints(self, robot: _Robot) -> list:
        if getattr(robot, 'movable', None) is None:
            cid = self._client
            robot.movable = [j for j in range(p.getNumJoints(robot.body, physicsClientId=cid))
                             if p.getJointInfo(robot.body, j, physicsClientId=cid)[2]
                             != p.JOINT_FIXED]
        return robot.movable

    def show_snapshot(self, name: str, snapshot: tuple) -> None:
        """Put robot ``name`` where a snapshot says (a view's world only: it moves bodies
        without stepping, so never call it on the world that simulates)."""
        self._require_open()
        robot, cid = self._robot(name), self._client
        pos, orn, joints = snapshot
        p.resetBasePositionAndOrientation(robot.body, pos, orn, physicsClientId=cid)
        p.resetJointStatesMultiDof(robot.body, self._movable_joints(robot),
                                   [[q] for q in joints], physicsClientId=cid)

    def body_id(self, name: str) -> int:
        """PyBullet body id of robot ``name`` (for visualisation and tests)."""
        return self._robot(name).body

    @property
    def client_id(self) -> int:
        """The private PyBullet physics client id."""
        self._require_open()
        return self._client

    def close(self) -> None:
        """Disconnect the physics client and remove the URDF files; idempotent."""
        if self._client is not None:
            try:
                p.disconnect(physicsClientId=self._client)
            finally:
                self._client = None
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None
