"""How far a column's references drift from the head's path per chain_reference option
(kinematic: every robot exactly on its reference, no plant).

    python -m sim_bridge.tools.chain_drift [--scenario convoy6] [--windows 0,4]

r1 drives its planned trajectory (the scenario's leader planner) exactly, r2's reference
is eq. 1 (exact variant) on it, and r3, r4, ... are path followers
(formation_kinematics.chain.PathFollowingVirtualRobot) each fed the reference of the
robot ahead, with the arc-length window of ``smooth_path`` (0: ``path``). Printed per
robot: the largest distance of its reference from r1's path and from r2's reference
path (the path the whole column drives with ``path``), both continued straight behind
r1's start pose (where the column stands at t = 0).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np
import yaml

from formation_base.planar import PlanarState
from formation_kinematics.chain import PathFollowingVirtualRobot
from formation_kinematics.virtual_robot import ExactVirtualRobot
from leader_planner.config import make_trajectory
from sim_bridge.run.launcher import repo_root


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance to the polyline (N x 2 arrays)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    out = np.empty(len(points))
    for k, p in enumerate(points):
        u = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.maximum(
            np.einsum('ij,ij->i', ab, ab), 1e-12), 0.0, 1.0)
        out[k] = np.min(np.hypot(*(a + u[:, None] * ab - p).T))
    return out


def column_paths(trajectory, duration: float, rhos, window_m: float, dt: float = 0.025):
    """The references' (x, y) per robot, head first, sampled every dt."""
    r2 = ExactVirtualRobot(rhos[0], 0.0)
    chain = [PathFollowingVirtualRobot(rho, 0.0, smoothing_m=window_m) for rho in rhos[1:]]
    paths = [[] for _ in range(len(rhos) + 1)]
    for k in range(int(round(duration / dt)) + 1):
        t = k * dt
        ref = trajectory.state(t)
        state = PlanarState(ref.x, ref.y, ref.theta, ref.v, ref.omega)
        paths[0].append((state.x, state.y))
        state = r2.update(state, t)
        paths[1].append((state.x, state.y))
        for i, robot in enumerate(chain):
            state = robot.update(state, t)
            paths[i + 2].append((state.x, state.y))
    return [np.asarray(p) for p in paths]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='convoy6')
    parser.add_argument('--windows', default='0,4')
    parser.add_argument('--duration', type=float, default=72.0)
    args = parser.parse_args(argv)
    params = yaml.safe_load((repo_root() / 'config' / args.scenario / 'params.yaml').read_text())
    planner = params['/r1/leader_planner']['ros__parameters']
    robots = params['/**']['ros__parameters']['robots']
    config = dict(planner['trajectory'])
    for key in ('wheelbase', 'max_steering_angle'):
        config.setdefault(key, params['/**']['ros__parameters'][key])
    trajectory = make_trajectory(config)
    rhos = [params[f'/{r}/virtual_robot']['ros__parameters']['rho'] for r in robots[1:]]
    print('| window [m] | ' + ' | '.join(f'{r} from r1 / r2 path [m]' for r in robots[1:])
          + ' |')
    print('|' + '---|' * len(robots))
    for w in (float(x) for x in args.windows.split(',')):
        paths = column_paths(trajectory, args.duration, rhos, w)
        # the column starts behind r1's start: both paths go on straight behind it
        behind = np.array([[paths[0][0][0] - 100.0, paths[0][0][1]]])
        lines = [np.vstack([behind, paths[0]]), np.vstack([behind, paths[1]])]
        cells = []
        for p in paths[1:]:
            moving = p[::8]
            cells.append(f'{_distance_to_polyline(moving, lines[0]).max():.3f} / '
                         f'{_distance_to_polyline(moving, lines[1]).max():.3f}')
        print(f'| {w:g} | ' + ' | '.join(cells) + ' |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
