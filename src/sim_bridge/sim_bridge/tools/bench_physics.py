"""Benchmark of PlantSim (not a test): raw PyBullet rate, control periods per wall second
and real-time factor for 1, 3 and 10 robots on flat and rough ground.

    python -m sim_bridge.tools.bench_physics [--steps 200] [--out bench/plant_physics.md]
"""
from __future__ import annotations

import argparse
import datetime
import math
import os
import time

import pybullet as p

from sim_bridge.physics.plant_sim import PlantSim, RobotSpec, RoughTerrainConfig, WorldConfig
from sim_bridge.physics.split_plant import SplitPlantSim
from sim_bridge.tools import machine


def _specs(count: int) -> list:
    """Robots on a 20 m grid, each to drive its own circle (no collisions)."""
    side = math.ceil(math.sqrt(count))
    return [RobotSpec(f'r{i + 1}', (20.0 * (i % side) - 20.0, 20.0 * (i // side) - 20.0, 0.0), 'drive')
            for i in range(count)]


EFFORT_DRIVE_NM = 1000.0   # [N m] an 'effort' robot's drive torque while timed


def _command(sim: PlantSim, name: str, actuator: str) -> None:
    """What the plant node applies each period: a command in the robot's actuator."""
    if actuator == 'effort':
        sim.set_effort(name, EFFORT_DRIVE_NM, 0.0)
    else:
        sim.set_drive(name, 2.0, 0.2)


class _EngineTimer:
    """While entered, times every p.stepSimulation call of this process (PlantSim's
    own): the engine's share of the very periods PlantSim is timed over, in their state
    (stepping the world afterwards without PlantSim's torques would time another state:
    robots under a constant drive torque, say, ever faster)."""

    def __init__(self):
        self.seconds = 0.0
        self._step = None

    def __enter__(self):
        self._step = step = p.stepSimulation

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return step(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0
        p.stepSimulation = timed
        return self

    def __exit__(self, *exc):
        p.stepSimulation = self._step


def _time_plant(sim: PlantSim, steps: int, actuators: dict) -> tuple:
    """Wall seconds for ``steps`` periods, each with a command and a state() per robot,
    and the seconds of those in PyBullet's stepping (this process's world only)."""
    with _EngineTimer() as engine:
        t0 = time.perf_counter()
        for _ in range(steps):
            for name in sim.robot_names:
                _command(sim, name, actuators[name])
            sim.step()
            for name in sim.robot_names:
                sim.state(name)
        wall = time.perf_counter() - t0
    return wall, engine.seconds


def measure_world(world: WorldConfig, specs: list, steps: int, repeats: int = 2,
                  workers: int = 0, ahead: int = 0, **plant_kwargs) -> dict:
    """Setup time [s], raw stepSimulation rate [sub-steps/s] and its real-time factor,
    PlantSim.step rate [periods/s] and real-time factor of one world, with a command and
    a state read per robot per period (what the plant node does). The raw rate is that
    of PyBullet's stepping inside those same periods (_EngineTimer). Timed ``repeats``
    times and the best of each kept (the machine is shared). plant_kwargs go to
    PlantSim (control_period, physics_substeps): the system benchmark times the world of
    a scenario with the plant's own settings. ``workers`` > 0: the robots shared over
    that many worker processes besides this one (SplitPlantSim, the plant's
    physics_workers); ``ahead`` > 0: that many robots each in a world of its own in one
    worker (the plant's physics_ahead; with no commands to wait for, a period sends
    them all before this process steps the rest). With either, the raw rate is not
    measured (NaN: no single world steps here)."""
    actuators = {spec.name: spec.actuator for spec in specs}
    t0 = time.perf_counter()
    split = bool(workers or ahead)
    sim = (SplitPlantSim(world, specs, workers=workers or 1, ahead=ahead, **plant_kwargs)
           if split else PlantSim(world, specs, **plant_kwargs))
    with sim:
        setup = time.perf_counter() - t0
        for _ in range(20):                       # warm up, get moving
            for name in sim.robot_names:
                _command(sim, name, actuators[name])
            sim.step()
        plant_s, raw_s = math.inf, math.inf
        for _ in range(repeats):
            wall, engine = _time_plant(sim, steps, actuators)
            plant_s, raw_s = min(plant_s, wall), min(raw_s, engine)
        period, substeps = sim.control_period, sim.physics_substeps
    raw_hz = math.nan if split else steps * substeps / raw_s
    raw_rtf = math.nan if split else steps * period / raw_s
    return {'robots': len(specs), 'setup_s': setup, 'raw_hz': raw_hz, 'raw_rtf': raw_rtf,
            'steps_per_s': steps / plant_s, 'rtf': steps * period / plant_s}


ROWS = (('flat', RoughTerrainConfig()), ('rough', RoughTerrainConfig()),
        ('rough, sphere wheels', RoughTerrainConfig(sphere_wheels=True)))


def measure(terrain: str, count: int, steps: int, repeats: int = 2,
            rough: RoughTerrainConfig = RoughTerrainConfig()) -> dict:
    """One row of this benchmark: ``count`` 'drive' robots on a grid. ``terrain`` is the
    row's label; it starts with the world's terrain ('rough, sphere wheels': the option
    RoughTerrainConfig.sphere_wheels, timed in the same run)."""
    world = WorldConfig(terrain=terrain.split(',')[0], rough=rough)
    return {'terrain': terrain, **measure_world(world, _specs(count), steps, repeats)}


def table(rows: list) -> str:
    lines = ['| terrain | robots | setup [s] | raw physics [sub-steps/s] | PlantSim [periods/s] | real-time factor |',
             '|---|---:|---:|---:|---:|---:|']
    for r in rows:
        lines.append(f"| {r['terrain']} | {r['robots']} | {r['setup_s']:.2f} | {r['raw_hz']:.0f} | "
                     f"{r['steps_per_s']:.0f} | {r['rtf']:.1f} |")
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=200, help='control periods timed per row')
    parser.add_argument('--out', default='bench/plant_physics.md', help='markdown file to write')
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error('--steps must be >= 1')
    rows = []
    for terrain, rough in ROWS:
        for count in (1, 3, 10):
            rows.append(measure(terrain, count, args.steps, rough=rough))
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    load = os.getloadavg()
    header = (f'# PlantSim physics benchmark\n\n'
              f'{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, '
              f'{machine.describe(load)} '
              f'(the machine is shared: figures vary with other users\' load).\n'
              f'Control period 0.025 s, 6 physics sub-steps (1/240 s); {args.steps} periods per row '
              f'(best of 2), '
              f'each robot gets a set_drive and a state() read every period; rough ground: default '
              f'RoughTerrainConfig (120 m square, 0.25 m grid, amplitude 0.15 m); the rows '
              f'"sphere wheels" with its option sphere_wheels (the wheels collide as spheres '
              f'of their radius). Raw physics = the time spent inside p.stepSimulation in '
              f'those periods.\n\n')
    text = header + table(rows) + '\n'
    out_dir = os.path.dirname(args.out)
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
    with open(args.out, 'w') as handle:
        handle.write(text)
    print(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
