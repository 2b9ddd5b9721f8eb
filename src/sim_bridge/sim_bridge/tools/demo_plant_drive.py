"""Demo of the plant physics alone (no ROS): two robots drive a circle on flat ground, then
two robots drive through a narrow canyon over rough terrain, with scripted commands; the
script prints what happened.

    python -m sim_bridge.tools.demo_plant_drive [--radius 10] [--speed 2]
"""
from __future__ import annotations

import argparse
import math

import numpy as np
import pybullet as p

from sim_bridge.physics.load_schedule import ramp
from sim_bridge.physics.plant_sim import CanyonConfig, PlantSim, RobotSpec, RoughTerrainConfig, WorldConfig

WHEELBASE_M = 1.9


def circle_demo(radius_m: float, speed_m_s: float) -> None:
    """r1 ('drive') gets the setpoint (v, atan(l / R)); r2 ('effort') is driven by a small
    torque law written here, carrying a load that ramps down as in simulation 1."""
    phi = math.atan(WHEELBASE_M / radius_m)
    specs = [RobotSpec('r1', (0.0, 0.0, 0.0), 'drive'),
             RobotSpec('r2', (0.0, 3 * radius_m, 0.0), 'effort', load=ramp(2000.0, -50.0, floor_kg=500.0))]
    with PlantSim(WorldConfig(), specs) as sim:
        lap_s = 2 * math.pi * radius_m / speed_m_s
        steps = int(round((lap_s + 5.0) / sim.control_period))
        track = {s.name: [] for s in specs}
        for _ in range(steps):
            sim.set_drive('r1', speed_m_s, phi)
            st = sim.state('r2')
            rolling = 0.015 * st.total_mass * 9.81 * 0.4    # feed-forward of rolling resistance [N m]
            drive = 3000.0 * (speed_m_s - st.v) + rolling
            steer = 600.0 * (phi - st.steering_angle) - 60.0 * st.steering_rate
            sim.set_effort('r2', drive, steer)
            sim.step()
            if sim.time > 5.0:                    # after the start-up transient
                for s in specs:
                    track[s.name].append(sim.state(s.name))
        print(f'circle: commanded R = {radius_m:.2f} m (phi = {phi:.4f} rad) at {speed_m_s:.2f} m/s, '
              f'{sim.time:.1f} s simulated')
        for s in specs:
            xy = np.array([(t.x, t.y) for t in track[s.name]])
            centre = xy.mean(axis=0)
            radii = np.linalg.norm(xy - centre, axis=1)
            v = np.array([t.v for t in track[s.name]])
            yaw_rate = np.array([t.yaw_rate for t in track[s.name]])
            last = track[s.name][-1]
            print(f'  {s.name} [{s.actuator:6}] radius {radii.mean():6.2f} m (+-{radii.std():.2f}), '
                  f'v {v.mean():.3f} m/s, yaw rate {yaw_rate.mean():.4f} rad/s '
                  f'(v tan(phi)/l = {v.mean() * math.tan(phi) / WHEELBASE_M:.4f}), '
                  f'load now {last.load_mass:.0f} kg, drive torque {last.drive_torque:.0f} N m')


def canyon_demo(speed_m_s: float) -> None:
    """A column of two 'drive' robots through a 5 m wide canyon on rough ground, steered by
    a scripted lane-keeping law (phi = -0.4 y - 1.2 yaw)."""
    canyon = CanyonConfig(centre_xy=(35.0, 0.0), heading_rad=0.0, length_m=30.0, width_m=5.0,
                          wall_height_m=3.0)
    rough = RoughTerrainConfig(amplitude_m=0.15, wavelength_m=4.0, extent_m=100.0, seed=4,
                               centre_xy=(30.0, 0.0))
    specs = [RobotSpec('r1', (0.0, 0.8, 0.0), 'drive'), RobotSpec('r2', (-8.0, -0.8, 0.1), 'drive')]
    with PlantSim(WorldConfig(terrain='rough', rough=rough, canyon=canyon), specs) as sim:
        walls = sim._bodies.walls
        clearance = {s.name: math.inf for s in specs}
        touches = {s.name: 0 for s in specs}
        tilt = {s.name: 0.0 for s in specs}
        exit_time = {}
        while sim.time < 45.0 and len(exit_time) < len(specs):
            for s in specs:
                st = sim.state(s.name)
                sim.set_drive(s.name, speed_m_s, -0.4 * st.y - 1.2 * st.yaw)
            sim.step()
            for s in specs:
                st = sim.state(s.name)
                body = sim.body_id(s.name)
                tilt[s.name] = max(tilt[s.name], abs(st.roll), abs(st.pitch))
                for wall in walls:
                    near = p.getClosestPoints(body, wall, 3.0, physicsClientId=sim.client_id)
                    if near:
                        clearance[s.name] = min(clearance[s.name], min(c[8] for c in near))
                    touches[s.name] += len(p.getContactPoints(bodyA=body, bodyB=wall,
                                                              physicsClientId=sim.client_id))
                if s.name not in exit_time and st.x > 35.0 + 15.0 + 3.0:
                    exit_time[s.name] = sim.time
        print(f'canyon: 5.0 m passage, x = 20..50 m, rough ground (amplitude 0.15 m), '
              f'{speed_m_s:.2f} m/s setpoint, {sim.time:.1f} s simulated')
        for s in specs:
            st = sim.state(s.name)
            passed = f'out of the canyon at t = {exit_time[s.name]:.1f} s' if s.name in exit_time \
                else 'did NOT get through'
            print(f'  {s.name}: {passed}; end pose ({st.x:.1f}, {st.y:.2f}) m, '
                  f'min wall clearance {clearance[s.name]:.2f} m, wall contacts {touches[s.name]}, '
                  f'max |roll|,|pitch| {tilt[s.name]:.3f} rad')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--radius', type=float, default=10.0, help='circle radius [m]')
    parser.add_argument('--speed', type=float, default=2.0, help='speed setpoint [m/s]')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.radius) and args.radius > 1.5):
        parser.error('--radius must be a finite number > 1.5 m (the steering limit)')
    if not (math.isfinite(args.speed) and 0.0 < args.speed <= 10.0):
        parser.error('--speed must be in (0, 10] m/s')
    circle_demo(args.radius, args.speed)
    canyon_demo(args.speed)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
