"""The world the robots drive in: flat ground or a seeded rough heightfield, an optional
canyon (two walls forming a narrow passage, simulation 2 of the paper) and friction
patches (rectangles where the tyre-ground friction coefficient differs).

The height grid is pure numpy and bitwise reproducible from its seed; ``build_world``
creates the PyBullet bodies in a given physics client.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from formation_base.checks import finite_float, float_pair, positive_float

TERRAINS = ('flat', 'rough')
GROUND_FRICTION = 1.0   # the contact's friction is the wheel's (tyre or patch) value times this


@dataclass(frozen=True)
class RoughTerrainConfig:
    """Seeded rough ground: a sum of random-direction waves around ``wavelength_m``,
    scaled so the highest point is +``amplitude_m`` or the lowest -``amplitude_m``."""

    amplitude_m: float = 0.15
    wavelength_m: float = 4.0
    extent_m: float = 120.0        # side of the square heightfield
    resolution_m: float = 0.25     # grid spacing
    seed: int = 0
    num_waves: int = 24
    centre_xy: tuple = (0.0, 0.0)
    # How wheels meet this ground. A cylinder wheel meets ~50 of the heightfield's
    # triangles a sub-step, each a GJK query: collision detection is half of rough
    # ground's physics, the solver (4 contact rows a wheel, 1 on flat ground) the rest.
    # sphere_wheels: the wheels collide as spheres of their radius (a rounded tyre), a
    # cheap sphere-triangle test: the physics 1.1-1.9x faster, but sim 2's final errors
    # (0.1-19 mm) move by up to 40 % and more (convergence times within 3 %, one 16 %),
    # so it is off by default (docs/design.md, bench/rough_wheels.md). Fewer solver
    # iterations than PyBullet's 50 make a braked robot creep down a slope.
    sphere_wheels: bool = False
    solver_iterations: int = 50
    # PyBullet's friction model and the solver's early stop on rough ground (flat ground
    # keeps PyBullet's defaults): cone friction (True, PyBullet's default) or the cheaper
    # pyramid approximation; the solver stops iterating once its residual is below
    # solver_residual (PyBullet's default 1e-7). False and 1e-6 make the physics 1.25x
    # faster but move sim 2's mm-level final errors by 15-38 %: options, off by default.
    cone_friction: bool = True
    solver_residual: float = 1e-7

    def validate(self) -> None:
        if finite_float('rough.amplitude_m', self.amplitude_m) < 0.0:
            raise ValueError(f'rough.amplitude_m must be >= 0, got {self.amplitude_m!r}')
        positive_float('rough.wavelength_m', self.wavelength_m)
        extent = positive_float('rough.extent_m', self.extent_m)
        res = positive_float('rough.resolution_m', self.resolution_m)
        cells = extent / res
        if cells < 2 or cells > 4096:
            raise ValueError(f'rough.extent_m / rough.resolution_m must be in [2, 4096], got {cells!r}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise ValueError(f'rough.seed must be an integer >= 0, got {self.seed!r}')
        if isinstance(self.num_waves, bool) or not isinstance(self.num_waves, numbers.Integral) \
                or not 1 <= self.num_waves <= 256:
            raise ValueError(f'rough.num_waves must be an integer in [1, 256], got {self.num_waves!r}')
        float_pair('rough.centre_xy', self.centre_xy)
        if not isinstance(self.sphere_wheels, bool):
            raise ValueError(f'rough.sphere_wheels must be true or false, got {self.sphere_wheels!r}')
        if not isinstance(self.cone_friction, bool):
            raise ValueError(f'rough.cone_friction must be true or false, got {self.cone_friction!r}')
        residual = finite_float('rough.solver_residual', self.solver_residual)
        if not 0.0 < residual <= 0.1:
            raise ValueError(f'rough.solver_residual must be in (0, 0.1], got {self.solver_residual!r}')
        if isinstance(self.solver_iterations, bool) or not isinstance(self.solver_iterations, numbers.Integral) \
                or not 1 <= self.solver_iterations <= 1000:
            raise ValueError('rough.solver_iterations must be an integer in [1, 1000], got '
                             f'{self.solver_iterations!r}')

    def grid_points(self) -> int:
        """Number of grid points along each side."""
        return int(round(self.extent_m / self.resolution_m)) + 1


@dataclass(frozen=True)
class CanyonConfig:
    """Two parallel walls forming a passage of ``width_m`` between their inner faces,
    ``length_m`` long, centred at ``centre_xy`` [m], running along ``heading_rad``."""

    centre_xy: tuple = (30.0, 0.0)
    heading_rad: float = 0.0
    length_m: float = 30.0
    width_m: float = 6.0
    wall_height_m: float = 3.0
    wall_thickness_m: float = 1.0
    friction: float = 0.3

    def validate(self) -> None:
        float_pair('canyon.centre_xy', self.centre_xy)
        finite_float('canyon.heading_rad', self.heading_rad)
        for name in ('length_m', 'width_m', 'wall_height_m', 'wall_thickness_m', 'friction'):
            positive_float(f'canyon.{name}', getattr(self, name))

    def wall_boxes(self, ground_depth_m: float) -> list:
        """[(centre (x, y, z) [m], half extents (hx, hy, hz) [m], yaw [rad])] of both walls;
        each wall reaches ``ground_depth_m`` below z = 0 so rough ground cannot undercut it."""
        cx, cy = self.centre_xy
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        offset = 0.5 * self.width_m + 0.5 * self.wall_thickness_m
        hz = 0.5 * (self.wall_height_m + ground_depth_m)
        zc = self.wall_height_m - hz
        boxes = []
        for side in (1.0, -1.0):
            x = cx - s * side * offset
            y = cy + c * side * offset
            boxes.append(((x, y, zc), (0.5 * self.length_m, 0.5 * self.wall_thickness_m, hz),
                          float(self.heading_rad)))
        return boxes


@dataclass(frozen=True)
class FrictionPatch:
    """A rectangle (``size_xy`` [m] along its own axes, rotated by ``yaw_rad``) where the
    tyre-ground friction coefficient is ``friction`` instead of the tyre's own value."""

    centre_xy: tuple
    size_xy: tuple
    friction: float
    yaw_rad: float = 0.0

    def validate(self, index: int = 0) -> None:
        float_pair(f'friction_patches[{index}].centre_xy', self.centre_xy)
        sx, sy = float_pair(f'friction_patches[{index}].size_xy', self.size_xy)
        if sx <= 0.0 or sy <= 0.0:
            raise ValueError(f'friction_patches[{index}].size_xy must be > 0, got {self.size_xy!r}')
        if finite_float(f'friction_patches[{index}].friction', self.friction) < 0.0:
            raise ValueError(f'friction_patches[{index}].friction must be >= 0, got {self.friction!r}')
        finite_float(f'friction_patches[{index}].yaw_rad', self.yaw_rad)

    def contains(self, x_m: float, y_m: float) -> bool:
        """Whether the point (x, y) [m] lies in the patch (edges included)."""
        dx, dy = x_m - self.centre_xy[0], y_m - self.centre_xy[1]
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        u, v = c * dx + s * dy, -s * dx + c * dy
        return abs(u) <= 0.5 * self.size_xy[0] and abs(v) <= 0.5 * self.size_xy[1]


def friction_at(patches, x_m: float, y_m: float, default: float) -> float:
    """Friction coefficient at (x, y): the last patch containing the point, else ``default``."""
    result = default
    for patch in patches:
        if patch.contains(x_m, y_m):
            result = float(patch.friction)
    return result


@dataclass(frozen=True)
class WorldConfig:
    """Everything about the world except the robots."""

    terrain: str = 'flat'
    rough: RoughTerrainConfig = field(default_factory=RoughTerrainConfig)
    canyon: CanyonConfig | None = None
    friction_patches: list = field(default_factory=list)
    gravity: float = 9.81          # [m/s^2], downwards
    settle_time_s: float = 0.5     # robots rest on the ground this long before t = 0

    def has_heightfield(self) -> bool:
        """Rough ground of amplitude 0 is flat ground: no heightfield, and no rough-ground
        contact settings (a heightfield of zeros would lie in the plane below it and every
        wheel would touch both: twice the contacts, and not the flat ground's)."""
        return self.terrain == 'rough' and self.rough.amplitude_m > 0.0

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.terrain not in TERRAINS:
            raise ValueError(f'world.terrain must be one of {TERRAINS}, got {self.terrain!r}')
        if not isinstance(self.rough, RoughTerrainConfig):
            raise ValueError(f'world.rough must be a RoughTerrainConfig, got {self.rough!r}')
        self.rough.validate()
        if self.canyon is not None:
            if not isinstance(self.canyon, CanyonConfig):
                raise ValueError(f'world.canyon must be a CanyonConfig or None, got {self.canyon!r}')
            self.canyon.validate()
        for i, patch in enumerate(self.friction_patches):
            if not isinstance(patch, FrictionPatch):
                raise ValueError(f'world.friction_patches[{i}] must be a FrictionPatch, got {patch!r}')
            patch.validate(i)
        positive_float('world.gravity', self.gravity)
        if finite_float('world.settle_time_s', self.settle_time_s) < 0.0:
            raise ValueError(f'world.settle_time_s must be >= 0 s, got {self.settle_time_s!r}')


def rough_height_grid(config: RoughTerrainConfig) -> np.ndarray:
    """Heights [m], shape (n, n), index [i, j] at x = x0 + i * res, y = y0 + j * res
    (grid centred on ``config.centre_xy``). Bitwise reproducible from ``config.seed``."""
    config.validate()
    n = config.grid_points()
    rng = np.random.Generator(np.random.PCG64(int(config.seed)))
    directions = rng.uniform(0.0, 2.0 * np.pi, config.num_waves)
    wavelengths = config.wavelength_m * rng.uniform(0.7, 1.4, config.num_waves)
    phases = rng.uniform(0.0, 2.0 * np.pi, config.num_waves)
    coords = (np.arange(n) - 0.5 * (n - 1)) * config.resolution_m
    gx, gy = np.meshgrid(coords, coords, indexing='ij')
    heights = np.zeros((n, n))
    for theta, lam, phase in zip(directions, wavelengths, phases):
        k = 2.0 * np.pi / lam
        heights += np.cos(k * (np.cos(theta) * gx + np.sin(theta) * gy) + phase)
    peak = np.max(np.abs(heights))
    if peak > 0.0:
        heights *= config.amplitude_m / peak
    return heights


def grid_height(config: RoughTerrainConfig, grid: np.ndarray, x_m: float, y_m: float) -> float:
    """Height [m] of the rough ground at (x, y), bilinear between grid points (PyBullet
    triangulates each cell, so this is within a few mm of the collision surface for
    wavelengths much longer than the resolution); the edge value outside the grid."""
    n = grid.shape[0]
    u = (x_m - config.centre_xy[0]) / config.resolution_m + 0.5 * (n - 1)
    v = (y_m - config.centre_xy[1]) / config.resolution_m + 0.5 * (n - 1)
    u = min(max(u, 0.0), n - 1.0)
    v = min(max(v, 0.0), n - 1.0)
    i, j = min(int(u), n - 2), min(int(v), n - 2)
    fu, fv = u - i, v - j
    return float((1 - fu) * (1 - fv) * grid[i, j] + fu * (1 - fv) * grid[i + 1, j]
                 + (1 - fu) * fv * grid[i, j + 1] + fu * fv * grid[i + 1, j + 1])


@dataclass
class WorldBodies:
    """PyBullet body ids of the world, kept by PlantSim."""

    ground: list             # bodies robots roll on (heightfield and/or plane)
    walls: list
    height_grid: np.ndarray | None


def build_world(client: int, world: WorldConfig) -> WorldBodies:
    """Create ground, canyon walls and gravity in physics client ``client``."""
    import pybullet as p  # imported here so the pure parts of this module need no pybullet

    world.validate()
    p.setGravity(0.0, 0.0, -float(world.gravity), physicsClientId=client)
    ground, walls, grid = [], [], None
    plane_z = 0.0
    if world.has_heightfield():
        cfg = world.rough
        grid = rough_height_grid(cfg)
        n = grid.shape[0]
        # PyBullet's heightfield data runs along x fastest: data[i + j * rows].
        data = grid.T.reshape(-1).tolist()
        shape = p.createCollisionShape(
            p.GEOM_HEIGHTFIELD, meshScale=[cfg.resolution_m, cfg.resolution_m, 1.0],
            heightfieldData=data, numHeightfieldRows=n, numHeightfieldColumns=n,
            flags=p.GEOM_CONCAVE_INTERNAL_EDGE, physicsClientId=client)
        zmid = 0.5 * (float(grid.min()) + float(grid.max()))  # heightfields are centred in z
        body = p.createMultiBody(0.0, shape, -1, [cfg.centre_xy[0], cfg.centre_xy[1], zmid],
                                 [0, 0, 0, 1], physicsClientId=client)
        p.changeVisualShape(body, -1, rgbaColor=[0.45, 0.4, 0.3, 1], physicsClientId=client)
        ground.append(body)
        plane_z = float(grid.min())
    plane_shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    plane = p.createMultiBody(0.0, plane_shape, -1, [0.0, 0.0, plane_z], [0, 0, 0, 1],
                              physicsClientId=client)
    ground.append(plane)
    for body in ground:
        p.changeDynamics(body, -1, lateralFriction=GROUND_FRICTION, restitution=0.0,
                         physicsClientId=client)
    if world.canyon is not None:
        depth = 1.0 + (float(world.rough.amplitude_m) if world.terrain == 'rough' else 0.0)
        for centre, half, yaw in world.canyon.wall_boxes(depth):
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(half), physicsClientId=client)
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=list(half),
                                         rgbaColor=[0.6, 0.6, 0.65, 1], physicsClientId=client)
            body = p.createMultiBody(0.0, shape, visual, list(centre),
                                     p.getQuaternionFromEuler([0.0, 0.0, yaw]), physicsClientId=client)
            p.changeDynamics(body, -1, lateralFriction=float(world.canyon.friction),
                             physicsClientId=client)
            walls.append(body)
    return WorldBodies(ground=ground, walls=walls, height_grid=grid)


def surface_heights(client: int, points_xy, top_m: float = 100.0) -> list:
    """Height [m] of whatever is hit by a vertical ray at each (x, y) (ground or walls)."""
    import pybullet as p

    starts = [[x, y, top_m] for x, y in points_xy]
    ends = [[x, y, -top_m] for x, y in points_xy]
    hits = p.rayTestBatch(starts, ends, physicsClientId=client)
    return [h[3][2] if h[0] >= 0 else -math.inf for h in hits]
