"""Study files: what a run is made of, and clear refusals of bad files."""
from pathlib import Path

import pytest
import yaml

from sim_bridge.study.spec import StudyError, load_study, resolve_study

REPO = Path(__file__).resolve().parents[2]


def _write(tmp_path, study):
    path = tmp_path / 'mine.yaml'
    path.write_text(yaml.safe_dump({'study': study}))
    return path


BASE = {'scenario': 'quick', 'modes': ['cm_dynamics', 'pid'], 'seeds': 3,
        'noise': {'odom_position_sigma': 0.01}}


def test_every_shipped_study_loads_and_has_ten_seeds_per_cell():
    for path in sorted((REPO / 'config' / 'studies').glob('*.yaml')):
        spec = load_study(path)
        if spec.name != 'smoke':
            assert spec.seeds >= 10, spec.name
        assert len(spec.runs()) == spec.seeds * len(spec.modes) * len(spec.variants)


def test_every_shipped_variant_has_load_schedules_the_plant_accepts():
    """A variant's schedule is checked here, not only by the plant of each of its runs
    (the load sweep's 1x variant once had times [0, 20, 20]: all its runs failed)."""
    from sim_bridge.plant.config import _load_schedule
    for path in sorted((REPO / 'config' / 'studies').glob('*.yaml')):
        spec = load_study(path)
        for variant in spec.variants:
            values = variant.params.get('plant', {})
            for robot in {k.split('.')[0] for k in values if '.load.' in k}:
                _load_schedule(robot, values)      # ConfigError names the parameter


def test_every_plant_parameter_a_shipped_study_sets_is_one_the_plant_declares():
    """A misspelt name would make every run of its variant fail at the plant's start."""
    from sim_bridge.plant.config import all_param_specs
    declared = all_param_specs([f'r{i}' for i in range(1, 11)])
    for path in sorted((REPO / 'config' / 'studies').glob('*.yaml')):
        spec = load_study(path)
        for plan in spec.runs():
            params = spec.run_params(plan)['/plant']['ros__parameters']
            assert set(_dotted(params)) <= set(declared), \
                (spec.name, plan.run_id, sorted(set(_dotted(params)) - set(declared)))


def _dotted(nested, prefix=''):
    for key, value in nested.items():
        if isinstance(value, dict):
            yield from _dotted(value, f'{prefix}{key}.')
        else:
            yield prefix + key


def test_a_run_gets_the_variant_the_noise_and_its_seed_as_a_params_file(tmp_path):
    spec = load_study(_write(tmp_path, {**BASE, 'terrain_seed': True, 'variants': [
        {'name': 'heavy', 'x': 2.0, 'params': {'plant': {'r2.load.initial': 4000.0}}}]}))
    plan = spec.runs()[-1]
    assert plan.run_id == 'heavy-pid-seed03'
    params = spec.run_params(plan)['/plant']['ros__parameters']
    assert params['r2'] == {'load': {'initial': 4000.0}}
    assert params['noise'] == {'odom_position_sigma': 0.01, 'seed': 3}
    assert params['world'] == {'rough': {'seed': 3}}
    # the same seed in the other mode: the same params (paired runs), another fingerprint
    other = next(p for p in spec.runs() if p.seed == 3 and p.mode == 'cm_dynamics')
    assert spec.run_params(other) == spec.run_params(plan)
    assert spec.fingerprint(other) != spec.fingerprint(plan)
    assert spec.fingerprint(plan) != spec.with_duration(3.0).fingerprint(plan)


def test_a_list_mixing_integers_and_floats_becomes_floats_as_ros_2_needs(tmp_path):
    """rcl refuses a params file with [0.0, 20.0, 48] ("Sequence should be of same type")."""
    spec = load_study(_write(tmp_path, {**BASE, 'variants': [
        {'name': 'ramp', 'params': {'plant': {'r2.load.times': [0.0, 20.0, 48],
                                              'r2.load.masses': [2000.0, 2000.0, 600],
                                              'r2.tags': [1, 2]}}}]}))
    load = spec.run_params(spec.runs()[0])['/plant']['ros__parameters']['r2']
    assert load['load']['times'] == [0.0, 20.0, 48.0]
    assert all(isinstance(v, float) for v in load['load']['times'] + load['load']['masses'])
    assert load['tags'] == [1, 2] and all(isinstance(v, int) for v in load['tags'])


def test_a_variant_may_turn_the_noise_off_but_not_the_seed(tmp_path):
    spec = load_study(_write(tmp_path, {**BASE, 'variants': [
        {'name': 'quiet', 'params': {'plant': {'noise.odom_position_sigma': 0.0,
                                               'noise.seed': 99}}}]}))
    params = spec.run_params(spec.runs()[0])['/plant']['ros__parameters']
    assert params['noise'] == {'odom_position_sigma': 0.0, 'seed': 1}


def test_runs_are_seed_major_so_a_stopped_study_has_pairs(tmp_path):
    spec = load_study(_write(tmp_path, BASE))
    assert [(p.seed, p.mode) for p in spec.runs()[:4]] == [
        (1, 'cm_dynamics'), (1, 'pid'), (2, 'cm_dynamics'), (2, 'pid')]


@pytest.mark.parametrize('change, words', [
    ({'modes': ['warp']}, 'modes'), ({'modes': []}, 'modes'), ({'seeds': 0}, 'seeds'),
    ({'noise': {'seed': 3}}, 'set per run'), ({'noise': {'odom_position_sigma': 'x'}}, 'number'),
    ({'bogus': 1}, 'unknown key'), ({'variants': [{'name': 'a b'}]}, 'name'),
    ({'variants': [{'name': 'a'}, {'name': 'a'}]}, 'distinct'),
    ({'claims': [{'name': 'c', 'metric': 'm', 'better': 'pid', 'than': 'x'}]}, 'not one of'),
    ({'duration': -1}, 'duration')])
def test_bad_studies_are_refused_naming_the_field(tmp_path, change, words):
    with pytest.raises(StudyError, match=words):
        load_study(_write(tmp_path, {**BASE, **change}))


def test_unknown_studies_list_the_known_ones(tmp_path):
    with pytest.raises(StudyError, match='sim1'):
        resolve_study('nope', REPO / 'config' / 'studies')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('study: [')
    with pytest.raises(StudyError, match='not valid YAML'):
        load_study(bad)
