"""The live 3-D window of ``--gui`` (PyBullet's own GUI; no ROS).

The window cannot change the physics: the plant simulates in its own DIRECT client, as
headless, and the window is a second world (the same terrain, canyon and robots, built
and settled once, never stepped) into which GuiMirror copies the robots' poses and joint
angles every few steps. It also moves the camera, draws robot names as debug text and the
virtual robots as red crosses, and reads the keyboard. (Simulating in the GUI client
itself would be as deterministic but ~25x slower: every PyBullet call waits for the
window's thread.)

Keys in the window: ``c`` the camera follows the formation's centroid, ``l`` the leader.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
from typing import Dict, Mapping, Optional, Sequence, Tuple

FOLLOW_MODES = ('centroid', 'leader')
KEYS = {ord('c'): 'centroid', ord('l'): 'leader'}
CAMERA_PITCH_DEG = -40.0
CAMERA_YAW_DEG = 30.0            # fixed: the view turns only when the user drags it
MIN_DISTANCE_M = 14.0


def display_problem(env: Mapping[str, str]) -> Optional[str]:
    """None if an X display can be opened (``$DISPLAY`` set and answering), else a
    sentence saying why not and what to do. Opens and closes one X connection."""
    display = env.get('DISPLAY', '').strip()
    hint = ('start one (e.g. `Xvfb :99 -screen 0 1280x1024x24 &` and DISPLAY=:99) or run '
            'without --gui')
    if not display:
        return f'--gui needs a display, and $DISPLAY is not set: {hint}'
    name = ctypes.util.find_library('X11') or 'libX11.so.6'
    try:
        xlib = ctypes.CDLL(name)
    except OSError as exc:
        return f'--gui needs libX11 to open display {display!r} ({exc}): install it or {hint}'
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(display.encode())
    if not handle:
        return f'--gui cannot open display {display!r} ($DISPLAY): is an X server running? {hint}'
    xlib.XCloseDisplay(handle)
    return None


def camera_target(positions: Mapping[str, Sequence[float]], follow: str,
                  leader: str) -> Tuple[float, float, float]:
    """Where the camera looks: the robots' centroid, or the leader's position."""
    if follow == 'leader' and leader in positions:
        x, y, z = positions[leader][:3]
        return float(x), float(y), float(z)
    n = len(positions)
    return tuple(sum(float(p[i]) for p in positions.values()) / n for i in range(3))


def camera_distance(positions: Mapping[str, Sequence[float]]) -> float:
    """Far enough to keep every robot in view: 1.6 x the largest distance between two
    robots, at least MIN_DISTANCE_M."""
    pts = list(positions.values())
    spread = max((math.hypot(a[0] - b[0], a[1] - b[1]) for a in pts for b in pts), default=0.0)
    return max(MIN_DISTANCE_M, 1.6 * spread)


def follow_after_keys(follow: str, pressed: Sequence[int]) -> str:
    """The follow mode after the keys just pressed (the last known key wins)."""
    for key in pressed:
        follow = KEYS.get(key, follow)
    return follow


class GuiMirror:
    """The window: a GUI copy of a plant's world, its camera, labels and markers.

    ``view``: a PlantSim built with ``gui=True`` from the plant's world and robots.
    Debug text and lines that are replaced wait for a frame of the window (~0.1 s each
    with software rendering), so the labels are attached to the robots' bodies once and
    the virtual robots are visual-only bodies (no collision shape, in the view's world)
    that are moved like the robots."""

    def __init__(self, view, robots: Sequence[str], follow: str = 'centroid',
                 leader: str = ''):
        import pybullet as p
        if follow not in FOLLOW_MODES:
            raise ValueError(f'follow must be one of {FOLLOW_MODES}, got {follow!r}')
        self._p = p
        self.view = view
        self._cid = cid = view.client_id
        self.robots = list(robots)
        self.follow = follow
        self.leader = leader or self.robots[0]
        for robot in self.robots:
            p.addUserDebugText(robot, (0.9, 0.0, 2.4), textColorRGB=(0.05, 0.05, 0.3),
                               textSize=1.6, parentObjectUniqueId=view.body_id(robot),
                               parentLinkIndex=-1, physicsClientId=cid)
        self._status = None
        self._show_status()
        self._markers: Dict[str, int] = {}

    def _show_status(self):
        p = self._p
        kwargs = {'replaceItemUniqueId': self._status} if self._status is not None else {}
        self._status = p.addUserDebugText(
            f'camera: {self.follow} (keys c / l)', (0.9, 0.0, 3.6),
            textColorRGB=(0.05, 0.05, 0.05), textSize=1.2,
            parentObjectUniqueId=self.view.body_id(self.leader), parentLinkIndex=-1,
            physicsClientId=self._cid, **kwargs)

    def _marker(self, robot: str) -> int:
        """A virtual robot's marker: a red cross with a longer stroke ahead, visual only."""
        if robot not in self._markers:
            p, cid = self._p, self._cid
            red = [0.9, 0.1, 0.1, 1.0]
            shapes = [p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=red,
                                          visualFramePosition=offset, physicsClientId=cid)
                      for half, offset in (([0.9, 0.06, 0.02], [0.3, 0.0, 0.0]),
                                           ([0.06, 0.6, 0.02], [0.0, 0.0, 0.0]))]
            base = p.createMultiBody(0.0, -1, shapes[0], [0, 0, -10], physicsClientId=cid,
                                     linkMasses=[0.0], linkCollisionShapeIndices=[-1],
                                     linkVisualShapeIndices=[shapes[1]],
                                     linkPositions=[[0, 0, 0]], linkOrientations=[[0, 0, 0, 1]],
                                     linkInertialFramePositions=[[0, 0, 0]],
                                     linkInertialFrameOrientations=[[0, 0, 0, 1]],
                                     linkParentIndices=[0], linkJointTypes=[p.JOINT_FIXED],
                                     linkJointAxis=[[0, 0, 1]])
            self._markers[robot] = base
        return self._markers[robot]

    def update(self, plant, states: Mapping[str, object],
               virtual: Mapping[str, Tuple[float, float, float]]) -> None:
        """Show the plant's robots as they are now (``plant``: the simulating PlantSim,
        only read; ``states``: its PlantSim.state per robot) and the virtual robots' poses
        (x, y, yaw) that are known."""
        p, cid = self._p, self._cid
        for robot in self.robots:
            self.view.show_snapshot(robot, plant.pose_snapshot(robot))
        events = p.getKeyboardEvents(physicsClientId=cid)
        pressed = [k for k, v in events.items() if v & p.KEY_WAS_TRIGGERED]
        follow = follow_after_keys(self.follow, pressed)
        if follow != self.follow:
            self.follow = follow
            self._show_status()
        positions = {r: (s.x, s.y, s.z) for r, s in states.items()}
        target = camera_target(positions, self.follow, self.leader)
        p.resetDebugVisualizerCamera(camera_distance(positions), CAMERA_YAW_DEG,
                                     CAMERA_PITCH_DEG, target, physicsClientId=cid)
        for robot, (vx, vy, vyaw) in virtual.items():
            z = positions.get(robot, (0.0, 0.0, 0.0))[2] + 0.3
            p.resetBasePositionAndOrientation(
                self._marker(robot), (vx, vy, z), p.getQuaternionFromEuler((0.0, 0.0, vyaw)),
                physicsClientId=cid)

    def close(self) -> None:
        self.view.close()
