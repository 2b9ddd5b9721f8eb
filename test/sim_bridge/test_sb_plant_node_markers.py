"""PlantNode in-process with a stand-in plant: markers of robots, canyon walls, patches."""
from types import SimpleNamespace

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from sim_bridge.plant.node import PlantNode


class StandInPlant:
    """The PlantSim API, no physics: every robot at (1, 2) heading 0.5 rad."""

    def __init__(self, world, robots, control_period, physics_substeps):
        self.names = [r.name for r in robots]
        self.closed = False

    def state(self, name):
        return SimpleNamespace(x=1.0, y=2.0, z=0.0, roll=0.0, pitch=0.0, yaw=0.5, v=0.0,
                               yaw_rate=0.0, lateral_speed=0.0, wheel_angle=0.0,
                               wheel_speed=0.0, steering_angle=0.0, steering_rate=0.0,
                               drive_torque=0.0, steering_torque=0.0, load_mass=2000.0)

    def close(self):
        self.closed = True


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


def test_markers_show_robots_canyon_and_patches(context):
    overrides = [Parameter('robots', value=['r1', 'r2']),
                 Parameter('r2.initial_pose', value=[0.0, -6.0, 0.0]),
                 Parameter('world.canyon.enabled', value=True),
                 Parameter('world.canyon.centre_xy', value=[40.0, 0.0]),
                 Parameter('world.canyon.width', value=6.0),
                 Parameter('world.friction_patches.centres', value=[10.0, 1.0]),
                 Parameter('world.friction_patches.sizes', value=[4.0, 2.0]),
                 Parameter('world.friction_patches.friction', value=[0.3])]
    node = PlantNode(plant_factory=StandInPlant, context=context, parameter_overrides=overrides)
    try:
        states = {r: node.plant.state(r) for r in node.robots}
        markers = node._markers(states, node.get_clock().now().to_msg()).markers
        assert [m.id for m in markers] == list(range(7))       # 2 x (body, label), 2 walls, 1 patch
        body, label = markers[0], markers[1]
        assert body.type == body.CUBE and label.text == 'r1' and markers[3].text == 'r2'
        assert body.pose.position.x == pytest.approx(1.0 + 0.95 * 0.8775825619, abs=1e-6)
        assert (body.scale.x, body.scale.y, body.scale.z) == (3.0, 1.8, 0.8)
        walls = markers[4:6]
        assert sorted(w.pose.position.y for w in walls) == pytest.approx([-3.5, 3.5])
        assert all(w.scale.x == 30.0 and w.pose.position.x == 40.0 for w in walls)
        patch = markers[6]
        assert (patch.pose.position.x, patch.scale.x, patch.scale.y) == (10.0, 4.0, 2.0)
        assert all(m.header.frame_id == 'map' for m in markers)
    finally:
        plant = node.plant
        node.close()
        node.destroy_node()
    assert plant.closed and node.plant is None
