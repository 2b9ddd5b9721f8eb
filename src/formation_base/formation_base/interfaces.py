"""The interface facts of the stack, stated once (pure): names, modes, the node graph.

Topic names are relative to a robot's namespace ``/<robot>`` unless they start with
``/``. The launcher, the plant's start-up wait, the replay harness and the interface
test of docs/interfaces.md all read the node graph from here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Tuple

WORLD_FRAME = 'map'              # REP 105: the one fixed frame of poses, markers and paths


def base_frame(robot: str) -> str:
    """A robot's body frame (rear-axle centre): odom's child_frame_id, cmd_vel's frame."""
    return f'{robot}/base_link'


def virtual_frame(robot: str) -> str:
    """The frame of a robot's reference (virtual_odom's child_frame_id)."""
    return f'{robot}/virtual'

# ---- topics (per robot, relative) -------------------------------------------------
ODOM = 'odom'                    # nav_msgs/Odometry, plant -> controllers
JOINT_STATES = 'joint_states'    # sensor_msgs/JointState, plant -> inner loop
LOAD_MASS = 'load_mass'          # std_msgs/Float64, plant -> bags (ground truth)
MODEL_TRUTH = 'model_truth'      # diagnostic_msgs/DiagnosticArray, plant -> bags (truth)
VIRTUAL_ODOM = 'virtual_odom'    # nav_msgs/Odometry, reference -> kinematic controller
FORMATION_LEADER = 'formation_leader'  # std_msgs/String (latched), virtual robot
# diagnostic_msgs/DiagnosticArray (latched), virtual robot: can a car drive its reference?
FORMATION_FEASIBILITY = 'formation_feasibility'
CMD_VEL = 'cmd_vel'              # geometry_msgs/TwistStamped, kinematic -> inner loop
FORMATION_ERROR = 'formation_error'    # geometry_msgs/Vector3Stamped (eq. 3)
CMD_EFFORT = 'cmd_effort'        # sensor_msgs/JointState, inner loop -> plant (torques)
CMD_DRIVE = 'cmd_drive'          # geometry_msgs/TwistStamped, inner loop -> plant
CM_STATE = 'cm_state'            # diagnostic_msgs/DiagnosticArray, inner loop -> bags
# ---- topics and services of the plant (absolute) -------------------------------------
CLOCK = '/clock'
PLANT_MARKERS = '/plant/markers'
PLANT_PAUSED_AT = '/plant/paused_at'
PLANT_RESUME = '/plant/resume'
# diagnostic_msgs/DiagnosticArray: the launcher's deaths and restarts ('launch: <process>'),
# the plant's real-time watchdog ('plant: watchdog <robot>')
DIAGNOSTICS = '/diagnostics'

TOPIC_TYPES = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    ODOM: 'nav_msgs/msg/Odometry',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    LOAD_MASS: 'std_msgs/msg/Float64',
    MODEL_TRUTH: 'diagnostic_msgs/msg/DiagnosticArray',
    VIRTUAL_ODOM: 'nav_msgs/msg/Odometry',
    FORMATION_LEADER: 'std_msgs/msg/String',
    FORMATION_FEASIBILITY: 'diagnostic_msgs/msg/DiagnosticArray',
    CMD_VEL: 'geometry_msgs/msg/TwistStamped',
    FORMATION_ERROR: 'geometry_msgs/msg/Vector3Stamped',
    CMD_EFFORT: 'sensor_msgs/msg/JointState',
    CMD_DRIVE: 'geometry_msgs/msg/TwistStamped',
    CM_STATE: 'diagnostic_msgs/msg/DiagnosticArray',
    PLANT_MARKERS: 'visualization_msgs/msg/MarkerArray',
    PLANT_PAUSED_AT: 'std_msgs/msg/Float64',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}


def robot_topic(robot: str, name: str) -> str:
    """Absolute name of a robot's topic: ``/<robot>/<name>``."""
    return name if name.startswith('/') else f'/{robot}/{name}'


# ---- joints and axes ------------------------------------------------------------------
# JointState names on joint_states and cmd_effort: rear-wheel drive, front steering.
JOINT_NAMES = ('rear_wheel', 'steering')
AXES = ('speed', 'steering')     # the inner loop's two SISO axes, in JOINT_NAMES' order

# ---- modes ----------------------------------------------------------------------------
# inner-loop mode -> the plant actuator it drives (effort: torques; drive: setpoints for
# the robot's own drive modules)
ACTUATOR_FOR_MODE = {'cm_dynamics': 'effort', 'pid': 'effort',
                     'cm_compensation': 'drive', 'passthrough': 'drive'}
INNER_LOOP_MODES = tuple(ACTUATOR_FOR_MODE)
ACTUATORS = ('effort', 'drive')
COMMAND_TOPIC_FOR_ACTUATOR = {'effort': CMD_EFFORT, 'drive': CMD_DRIVE}
# The characteristic-model laws (cm_dynamics.axis_controller): 'practical' (incremental
# model inversion, the default), 'practical-bias' (equivalent control with an identified
# bias), 'paper' (eqs. 16-18 as printed).
CM_LAWS = ('practical', 'practical-bias', 'paper')
# Keys of each axis' DiagnosticStatus on cm_state, in order: modes cm_dynamics,
# cm_compensation and pid (pid sends f1, f2, g0 as nan: it identifies nothing; saturated
# is 1.0 when u was clipped at the axis' limit, else 0.0) ...
CM_STATE_KEYS = ('mode', 'reference', 'measured', 'e', 's', 'u', 'f1', 'f2', 'g0', 'saturated')
# ... and mode passthrough (no controller: u is 0, e = measured - reference).
PASSTHROUGH_STATE_KEYS = ('mode', 'reference', 'measured', 'u', 'e')
ROLES = ('leader', 'follower')


def command_topic(mode: str) -> str:
    """The command topic (relative) the inner loop publishes in ``mode``."""
    return COMMAND_TOPIC_FOR_ACTUATOR[ACTUATOR_FOR_MODE[mode]]


# ---- the node graph of one robot ------------------------------------------------------
@dataclass(frozen=True)
class ChainNode:
    """One node of a robot's chain: where it lives and what it reads and writes.

    ``subscribes``/``publishes`` hold relative topic names; ``LEADER_ODOM`` stands for
    the leader's odometry (``/<leader>/odom``), ``COMMAND`` for the mode's command topic.
    """

    name: str                    # node name, in the robot's namespace
    module: str                  # python -m module that runs it
    subscribes: Tuple[str, ...]
    publishes: Tuple[str, ...]
    optional: Tuple[str, ...] = ()   # subscriptions that depend on the node's parameters
    node_class: str = ''         # the Node subclass in ``module`` (hosting in a container)

    @property
    def component(self) -> str:
        """``module:Class``, as formation_base.container's ``--node`` takes it."""
        return f'{self.module}:{self.node_class}'


LEADER_ODOM = '<leader>/odom'
# the leader's reference, read in a chain (a leader that is itself a follower) by the
# chain_reference options that feed it forward (formation_kinematics.chain)
LEADER_VIRTUAL_ODOM = '<leader>/virtual_odom'
COMMAND = '<command>'

REFERENCE_NODES = {
    'leader': ChainNode('leader_planner', 'leader_planner.planner_node',
                        (ODOM,), (VIRTUAL_ODOM,), node_class='LeaderPlannerNode'),
    'follower': ChainNode('virtual_robot', 'formation_kinematics.virtual_robot_node',
                          (LEADER_ODOM, LEADER_VIRTUAL_ODOM),
                          (VIRTUAL_ODOM, FORMATION_LEADER, FORMATION_FEASIBILITY),
                          optional=(LEADER_VIRTUAL_ODOM,),   # only in a chain
                          node_class='VirtualRobotNode'),
}
CONTROLLER_NODES = (
    ChainNode('kinematic_controller', 'formation_kinematics.kinematic_controller_node',
              (ODOM, VIRTUAL_ODOM), (CMD_VEL, FORMATION_ERROR),
              node_class='KinematicControllerNode'),
    ChainNode('inner_loop', 'cm_dynamics.inner_loop_node',
              (CMD_VEL, JOINT_STATES, ODOM), (COMMAND, CM_STATE),
              optional=(ODOM,),    # odom only with speed_measurement: odom (the default)
              node_class='InnerLoopNode'),
)
# What the plant publishes per robot, and reads.
PLANT_PUBLISHES = (ODOM, JOINT_STATES, LOAD_MASS, MODEL_TRUTH)
PLANT_SUBSCRIBES = (CMD_EFFORT, CMD_DRIVE)


def chain_nodes(role: str) -> Tuple[ChainNode, ...]:
    """The nodes of one robot's chain, in data-flow order: reference, kinematic, inner."""
    return (REFERENCE_NODES[role],) + CONTROLLER_NODES


def resolve_topic(robot: str, name: str, mode: str, leader: str = '') -> str:
    """Absolute name of a chain topic, placeholders resolved."""
    if name == COMMAND:
        name = command_topic(mode)
    if name == LEADER_ODOM:
        return robot_topic(leader, ODOM)
    if name == LEADER_VIRTUAL_ODOM:
        return robot_topic(leader, VIRTUAL_ODOM)
    return robot_topic(robot, name)


def required_readers(robot: str, role: str, mode: str, leader: str = '') -> Dict[str, set]:
    """Absolute topic -> the nodes (``/<robot>/<node>``) of this robot's chain that must
    read it before t = 0 is published (optional subscriptions left out)."""
    out: Dict[str, set] = {}
    for node in chain_nodes(role):
        for name in node.subscribes:
            if name in node.optional or (name in (LEADER_ODOM, LEADER_VIRTUAL_ODOM)
                                         and not leader):
                continue
            topic = resolve_topic(robot, name, mode, leader)
            out.setdefault(topic, set()).add(f'/{robot}/{node.name}')
    return out


def plant_startup_links(robot: str, actuator: str) -> Tuple[str, Tuple[str, ...]]:
    """What the plant waits for per robot before it publishes t = 0 (absolute names):
    a publisher of the robot's command topic (its inner loop) and a reader of at least
    one of the states it publishes to the chain (odometry, joint states)."""
    return (robot_topic(robot, COMMAND_TOPIC_FOR_ACTUATOR[actuator]),
            tuple(robot_topic(robot, t) for t in PLANT_PUBLISHES if t in (ODOM, JOINT_STATES)))


def chain_links(robot: str, mode: str) -> List[str]:
    """The topics that carry one robot's step from the plant round to the plant."""
    return [robot_topic(robot, t) for t in (ODOM, JOINT_STATES, VIRTUAL_ODOM, CMD_VEL,
                                            command_topic(mode))]


def node_outputs(role: str) -> Dict[str, Tuple[str, ...]]:
    """Node name -> the relative topics it publishes (COMMAND unresolved)."""
    return {node.name: node.publishes for node in chain_nodes(role)}
