"""sim_bridge.tools.identification_replay: the replay is the inner loop's identifier on
recorded samples, and freeze_when_saturated skips the samples the axis would skip."""
import numpy as np

from cm_dynamics import defaults
from sim_bridge.tools import identification_replay as ir

PERIOD = 0.025     # [s]
TRUE_G0 = defaults.speed_g0(PERIOD, 3500.0)   # a heavier robot than the initial estimate


def integrator_run(n=1200, seed=4):
    """Speed x(k+1) = x(k) + g0 u(k) - 0.002 (rolling resistance), u a random input that
    is clipped at the torque limit every other period."""
    config = defaults.default_axis_config('torque', 'speed')
    rng = np.random.default_rng(seed)
    u = np.clip(rng.normal(0.0, 1500.0, n), config['u_min'], config['u_max'])
    u[::2] = config['u_max']
    x = np.zeros(n)
    for k in range(n - 1):
        x[k + 1] = x[k] + TRUE_G0 * u[k] - 0.002
    row = {'t': PERIOD * np.arange(n), 'measured': x, 'u': u, 'reference': np.zeros(n),
           'saturated': (np.abs(u) >= config['u_max']).astype(float)}
    return config, row


def test_replay_identifies_the_gain_of_an_integrator():
    config, row = integrator_run()
    g0 = ir.replay(row, config, compensation=False)
    assert abs(g0[-1] - TRUE_G0) / TRUE_G0 < 0.02
    assert abs(g0[0] - config['g0_init']) < 1e-15     # nothing learnt before 3 samples


def test_freeze_when_saturated_skips_every_sample_next_to_a_clipped_input():
    config, row = integrator_run()
    frozen = ir.replay(row, {**config, 'freeze_when_saturated': True}, compensation=False)
    # every other input is clipped: each update has u(k-1) or u(k-2) clipped
    assert np.all(frozen == config['g0_init'])
    row['saturated'][:] = 0.0
    assert abs(ir.replay(row, {**config, 'freeze_when_saturated': True}, False)[-1]
               - TRUE_G0) / TRUE_G0 < 0.02


def test_saturation_from_the_limits_when_the_bag_has_no_flag():
    config, row = integrator_run()
    flagged = ir.saturated_periods(row, config)
    row['saturated'] = np.full(len(row['u']), np.nan)
    assert np.array_equal(ir.saturated_periods(row, config), flagged)
    assert len(row['u']) / 2 <= flagged.sum() <= 0.6 * len(row['u'])
