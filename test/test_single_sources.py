"""Facts stated once: each test ties a value used in one place to its single source."""
from pathlib import Path

import pytest

from cm_dynamics import defaults
from formation_base import interfaces
from formation_base.robot import RobotParams, factory_drive_gains
from sim_bridge.physics.drive_modules import tuned_gains
from sim_bridge.run.launcher import RunOptions, launch_overrides
from sim_bridge.run.scenario import load_scenario, resolve_scenario_path

REPO = Path(__file__).resolve().parents[1]


def test_inner_loop_priors_come_from_the_robot_the_plant_is_built_from():
    robot = RobotParams()
    assert defaults.WHEEL_RADIUS == robot.wheel_radius_m
    assert defaults.MAX_DRIVE_TORQUE == robot.max_drive_torque_nm
    assert defaults.RACK_INERTIA == robot.steering_inertia_kg_m2
    assert defaults.RACK_DAMPING == robot.steering_damping_nms_per_rad
    assert defaults.NOMINAL_MASS == pytest.approx(
        robot.effective_translational_mass_kg(robot.nominal_load_kg))
    low, high = defaults.MASS_RANGE
    assert low < robot.effective_translational_mass_kg(0.0) < high
    # the speed axis' g0 bounds contain the g0 of every load from empty to MAX_LOAD
    config = defaults.default_axis_config('torque', 'speed')
    for load in (0.0, robot.nominal_load_kg, defaults.MAX_LOAD):
        g0 = defaults.speed_g0(0.025, robot.effective_translational_mass_kg(load))
        assert config['g0_bounds'][0] <= g0 <= config['g0_bounds'][1]


def test_factory_gains_are_the_plants_drive_module_gains():
    robot = RobotParams()
    plant = tuned_gains(robot.effective_translational_mass_kg(robot.nominal_load_kg),
                        robot.wheel_radius_m, robot.steering_inertia_kg_m2,
                        robot.steering_damping_nms_per_rad)
    speed, steering = defaults.factory_pid_config('speed'), defaults.factory_pid_config('steering')
    assert (speed['kp'], speed['ki']) == (plant.speed_kp, plant.speed_ki)
    assert (steering['kp'], steering['kd']) == (plant.steer_kp, plant.steer_kd)
    assert factory_drive_gains(robot)['speed_kp'] == plant.speed_kp


@pytest.mark.parametrize('name', ['quick', 'sim1_circle', 'sim2_canyon'])
def test_the_inner_loops_run_at_the_plants_control_period(name, tmp_path):
    scenario = load_scenario(resolve_scenario_path(name, REPO / 'config'),
                             formations_file=REPO / 'config' / 'formations.yaml')
    opts = RunOptions(scenario=scenario, mode=scenario.mode, duration=1.0, realtime=False,
                      run_dir=tmp_path, record_dir=None)
    overrides = launch_overrides(opts)
    period = scenario.plant_parameter('control_period')
    for robot in scenario.robots:
        assert overrides[f'/{robot}/inner_loop']['ros__parameters']['control_period'] == period


def test_modes_laws_and_actuators_have_one_list():
    from cm_dynamics import axis_controller, inner_loop_node
    from sim_bridge.plant import config as plant_config
    assert set(inner_loop_node.STRUCTURES) == set(interfaces.INNER_LOOP_MODES)
    assert plant_config.ACTUATORS == interfaces.ACTUATORS
    assert set(interfaces.ACTUATOR_FOR_MODE.values()) == set(interfaces.ACTUATORS)
    assert axis_controller.CM_LAWS is interfaces.CM_LAWS


def test_the_plant_waits_at_start_up_for_the_links_of_the_node_graph():
    from formation_base import interfaces as itf
    assert itf.plant_startup_links('r2', 'effort') == ('/r2/cmd_effort',
                                                       ('/r2/odom', '/r2/joint_states'))
    assert itf.plant_startup_links('r3', 'drive')[0] == '/r3/cmd_drive'
    # the command topic is the one the inner loop publishes in a mode of that actuator
    for mode, actuator in itf.ACTUATOR_FOR_MODE.items():
        assert itf.plant_startup_links('r1', actuator)[0] == itf.robot_topic(
            'r1', itf.command_topic(mode))
    source = (Path(__file__).parents[1] / 'src/sim_bridge/sim_bridge/plant/node.py').read_text()
    assert 'plant_startup_links(' in source
