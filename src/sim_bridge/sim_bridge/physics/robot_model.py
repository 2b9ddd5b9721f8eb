"""The heavy car-like robot as PyBullet sees it: its URDF, steering geometry and rack.

Pure Python + numpy (no pybullet, no rclpy); the parameters are formation_base.robot's.
PlantSim writes the URDF text to a file and loads it. The model frame of the chassis link is the centre of the chassis box, which is
also its centre of mass (the load is spread through the box), so PyBullet's base pose
(the COM pose) is the box centre; the rear-axle centre, whose pose the plant reports
(eq. 2 of the paper), sits at ``rear_axle_in_chassis()`` in that frame.
"""
from __future__ import annotations

import math

from formation_base.robot import RobotParams

# Joint names in the URDF; PlantSim looks indices up by these names.
REAR_WHEEL_JOINTS = ('rear_left_wheel_joint', 'rear_right_wheel_joint')
FRONT_STEER_JOINTS = ('front_left_steer_joint', 'front_right_steer_joint')
FRONT_WHEEL_JOINTS = ('front_left_wheel_joint', 'front_right_wheel_joint')
FRONT_AXLE_JOINT = 'front_axle_roll_joint'



def box_inertia_diagonal(mass_kg: float, length_m: float, width_m: float,
                         height_m: float) -> tuple:
    """Principal inertia [kg m^2] of a uniform solid box (x = length, y = width, z = height)."""
    k = mass_kg / 12.0
    return (k * (width_m ** 2 + height_m ** 2),
            k * (length_m ** 2 + height_m ** 2),
            k * (length_m ** 2 + width_m ** 2))


def chassis_inertia_diagonal(params: RobotParams, load_kg: float) -> tuple:
    """Chassis inertia [kg m^2] with the load spread uniformly through the chassis box.

    Keeps the COM at the box centre whatever the load, so the load changes mass and
    inertia consistently and never moves the COM (NOTES: set it after changeDynamics).
    """
    return box_inertia_diagonal(params.chassis_mass_kg + load_kg, params.chassis_length_m,
                                params.chassis_width_m, params.chassis_height_m)


def ackermann_wheel_angles(steering_angle_rad: float, wheelbase_m: float,
                           track_m: float) -> tuple:
    """(left, right) front-wheel angles [rad] for a bicycle-equivalent angle phi.

    Ackermann geometry: both front wheels' axles pass through the turn centre on the rear
    axle line, tan(phi_in/out) = l tan(phi) / (l -+ (w/2) tan(phi)). With phi > 0 (left
    turn) the left wheel is the inner one; the signed formula covers both signs.
    """
    t = math.tan(steering_angle_rad)
    half = 0.5 * track_m
    left = math.atan(wheelbase_m * t / (wheelbase_m - half * t))
    right = math.atan(wheelbase_m * t / (wheelbase_m + half * t))
    return left, right


def rolling_resistance_torques(params: RobotParams, normal_forces_n, omegas_rad_s) -> list:
    """Each wheel's torque [N m] of rolling resistance, -c_rr N r tanh(v / v_s) with
    v = omega r, from its normal force N [N] and its speed omega [rad/s]."""
    c_rr, r = params.rolling_resistance_coeff, params.wheel_radius_m
    v_s = params.rolling_resistance_speed_m_s
    return [-c_rr * n * r * math.tanh(w * r / v_s) for n, w in zip(normal_forces_n, omegas_rad_s)]


class SteeringRack:
    """The 1-DOF steering rack J phi'' + b phi' = tau, clamped at +-max angle.

    Integrated exactly over each sub-step for a constant torque (first-order in the rate),
    so it stays accurate whatever the sub-step. At the end stop the rate is zeroed.
    The tyres' aligning torque is not modelled: the knuckles follow the rack kinematically.
    """

    def __init__(self, inertia_kg_m2: float, damping_nms_per_rad: float, max_angle_rad: float,
                 angle_rad: float = 0.0, rate_rad_s: float = 0.0):
        self.inertia_kg_m2 = float(inertia_kg_m2)
        self.damping_nms_per_rad = float(damping_nms_per_rad)
        self.max_angle_rad = float(max_angle_rad)
        self.angle_rad = float(angle_rad)
        self.rate_rad_s = float(rate_rad_s)

    def advance(self, torque_nm: float, dt_s: float) -> None:
        """Integrate the rack over ``dt_s`` [s] under a constant ``torque_nm`` [N m]."""
        j, b = self.inertia_kg_m2, self.damping_nms_per_rad
        w0 = self.rate_rad_s
        if b > 0.0:
            a = b / j
            w_ss = torque_nm / b
            decay = math.exp(-a * dt_s)
            rate = w_ss + (w0 - w_ss) * decay
            angle = self.angle_rad + w_ss * dt_s + (w0 - w_ss) * (1.0 - decay) / a
        else:
            acc = torque_nm / j
            rate = w0 + acc * dt_s
            angle = self.angle_rad + w0 * dt_s + 0.5 * acc * dt_s ** 2
        if angle > self.max_angle_rad:
            angle, rate = self.max_angle_rad, 0.0
        elif angle < -self.max_angle_rad:
            angle, rate = -self.max_angle_rad, 0.0
        self.angle_rad, self.rate_rad_s = angle, rate


def _inertial(mass: float, ixx: float, iyy: float, izz: float) -> str:
    return (f'<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>')


def _wheel_link(name: str, p: RobotParams, sphere_collision: bool = False) -> str:
    m, r, h = p.wheel_mass_kg, p.wheel_radius_m, p.wheel_width_m
    i_diam = m * (3.0 * r ** 2 + h ** 2) / 12.0
    # Cylinder along the local y axis (the axle): URDF cylinders lie along z, rotate by roll.
    geom = f'<origin xyz="0 0 0" rpy="{math.pi / 2!r} 0 0"/><geometry><cylinder radius="{r!r}" length="{h!r}"/></geometry>'
    collision = f'<geometry><sphere radius="{r!r}"/></geometry>' if sphere_collision else geom
    return (f'<link name="{name}">{_inertial(m, i_diam, p.wheel_spin_inertia_kg_m2(), i_diam)}'
            f'<visual>{geom}<material name="tyre"><color rgba="0.1 0.1 0.1 1"/></material></visual>'
            f'<collision>{collision}</collision></link>')


def robot_urdf(params: RobotParams, name: str = 'robot', sphere_wheels: bool = False) -> str:
    """URDF text of the robot: chassis box (base), two rear wheels on continuous joints,
    a front axle beam pivoting in roll about the chassis' long axis (as on heavy off-road
    vehicles: without suspension it keeps all four wheels on rough ground, where a rigid
    four-wheeler stands on three or two), carrying two knuckles on revolute (steer) joints,
    each carrying a continuous wheel.

    Joint damping and friction are zero: all resistance is modelled explicitly.
    ``sphere_wheels``: the wheels collide as spheres of the wheel radius (a rounded tyre:
    the rough-ground option RoughTerrainConfig.sphere_wheels); they look like cylinders.
    """
    p = params
    lx, ly, lz = p.chassis_length_m, p.chassis_width_m, p.chassis_height_m
    ixx, iyy, izz = chassis_inertia_diagonal(p, 0.0)
    ax, _, az = p.rear_axle_in_chassis()
    half = 0.5 * p.track_m
    km = p.knuckle_mass_kg
    ki = km * 0.01  # a small, solid lump at the kingpin [kg m^2]
    steer_limit = 1.5
    parts = [f'<?xml version="1.0"?><robot name="{name}">',
             f'<link name="chassis">{_inertial(p.chassis_mass_kg, ixx, iyy, izz)}'
             f'<visual><geometry><box size="{lx!r} {ly!r} {lz!r}"/></geometry>'
             f'<material name="body"><color rgba="0.8 0.5 0.1 1"/></material></visual>'
             f'<collision><geometry><box size="{lx!r} {ly!r} {lz!r}"/></geometry></collision></link>']
    dyn = '<dynamics damping="0" friction="0"/>'
    for joint, side in zip(REAR_WHEEL_JOINTS, (1.0, -1.0)):
        link = joint.replace('_joint', '')
        parts.append(_wheel_link(link, p, sphere_wheels))
        parts.append(f'<joint name="{joint}" type="continuous"><parent link="chassis"/><child link="{link}"/>'
                     f'<origin xyz="{ax!r} {side * half!r} {az!r}" rpy="0 0 0"/><axis xyz="0 1 0"/>{dyn}</joint>')
    am = p.front_axle_mass_kg
    a_roll = am * p.track_m ** 2 / 12.0  # a slender beam across the track
    roll = p.front_axle_roll_limit_rad
    parts.append(f'<link name="front_axle">{_inertial(am, a_roll, a_roll, am * 0.01)}</link>')
    parts.append(f'<joint name="{FRONT_AXLE_JOINT}" type="revolute"><parent link="chassis"/>'
                 f'<child link="front_axle"/><origin xyz="{ax + p.wheelbase_m!r} 0 {az!r}" rpy="0 0 0"/>'
                 f'<axis xyz="1 0 0"/><limit lower="{-roll!r}" upper="{roll!r}" effort="0" velocity="100"/>'
                 f'{dyn}</joint>')
    for steer, wheel, side in zip(FRONT_STEER_JOINTS, FRONT_WHEEL_JOINTS, (1.0, -1.0)):
        knuckle = steer.replace('_steer_joint', '_knuckle')
        wheel_link = wheel.replace('_joint', '')
        parts.append(f'<link name="{knuckle}">{_inertial(km, ki, ki, ki)}</link>')
        parts.append(f'<joint name="{steer}" type="revolute"><parent link="front_axle"/><child link="{knuckle}"/>'
                     f'<origin xyz="0 {side * half!r} 0" rpy="0 0 0"/>'
                     f'<axis xyz="0 0 1"/><limit lower="{-steer_limit!r}" upper="{steer_limit!r}" '
                     f'effort="{p.knuckle_max_force_nm!r}" velocity="100"/>{dyn}</joint>')
        parts.append(_wheel_link(wheel_link, p, sphere_wheels))
        parts.append(f'<joint name="{wheel}" type="continuous"><parent link="{knuckle}"/><child link="{wheel_link}"/>'
                     f'<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>{dyn}</joint>')
    parts.append('</robot>')
    return '\n'.join(parts)
