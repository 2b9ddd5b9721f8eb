"""The README's study block: a study whose results this checkout lacks keeps its section
(and its report), so a clone without results cannot wipe what the runs once showed."""
import json
import shutil

from sim_bridge.study.readme import BEGIN, END, rewrite_readme
from sim_bridge.study.report import write_report
from sim_bridge.study.runner import result_path
from sim_bridge.study.spec import load_study

OLD_SIM1 = ['**`sim1`** — Simulation 1 (as measured before). 40 of 40 runs finished.', '',
            '| claim | ... |', '']


def _root(tmp_path, repo_root):
    root = tmp_path / 'repo'
    (root / 'config' / 'studies').mkdir(parents=True)
    for name in ('sim1', 'sim2'):
        shutil.copy(repo_root / 'config' / 'studies' / f'{name}.yaml',
                    root / 'config' / 'studies')
    (root / 'README.md').write_text('intro\n' + BEGIN + '\n' + '\n'.join(OLD_SIM1) + '\n'
                                    + END + '\nrest\n')
    return root


def test_a_study_without_results_keeps_its_section_and_one_never_run_says_so(tmp_path,
                                                                              repo_root):
    root = _root(tmp_path, repo_root)
    text = rewrite_readme(root).read_text()
    assert text.startswith('intro\n') and text.endswith(END + '\nrest\n')
    block = text.split(BEGIN, 1)[1].split(END, 1)[0]
    assert '\n'.join(OLD_SIM1) in block
    assert '**`sim2`**' in block and 'Not run yet: `scripts/study.sh sim2`' in block
    assert rewrite_readme(root).read_text() == text          # stable when run again


def test_the_report_of_a_study_without_results_here_is_left_as_it_is(tmp_path, repo_root):
    spec = load_study(repo_root / 'config' / 'studies' / 'sim1.yaml')
    out = tmp_path / 'sim1'
    out.mkdir()
    (out / 'report.md').write_text('# the report of 40 runs\n')
    assert write_report(spec, out).read_text() == '# the report of 40 runs\n'


def test_a_study_that_claims_nothing_gets_no_empty_claims_table(tmp_path, repo_root):
    """sim2_identification only measures: its section is the identification line."""
    root = _root(tmp_path, repo_root)
    shutil.copy(repo_root / 'config' / 'studies' / 'sim2_identification.yaml',
                root / 'config' / 'studies')
    spec = load_study(root / 'config' / 'studies' / 'sim2_identification.yaml')
    assert not spec.claims
    for plan in spec.runs():
        path = result_path(root / 'study' / spec.name, plan)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({
            'fingerprint': spec.fingerprint(plan), 'variant': plan.variant.name,
            'mode': plan.mode, 'seed': plan.seed,
            'metrics': {'r2.speed.g0_median_rel_error': 0.25}}))
    block = rewrite_readme(root).read_text().split(BEGIN, 1)[1].split(END, 1)[0]
    section = block.split('**`sim2_identification`**', 1)[1]
    n = len(spec.runs())
    assert f'{n} of {n} runs finished' in section
    assert '| claim |' not in section
    assert 'cm_compensation r2.speed: 25 %' in section
