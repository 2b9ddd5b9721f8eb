"""The README's "What the paper claims and what we measured" block, from the studies.

``scripts/study.sh --readme`` rewrites the text between the two marker lines of
README.md from the finished runs of every study of config/studies (except the smoke
study): per claim and variant the two modes' mean ± std, the verdict and its test, and
the identification error. Nothing is typed by hand, so the README says what the runs say.
A study whose results this checkout does not have (``study/<name>/results/`` missing,
e.g. runs from before results were kept) keeps the section the block already has.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List

from sim_bridge.study import stats
from sim_bridge.study.report import load_results, verdicts
from sim_bridge.study.spec import load_study

BEGIN = '<!-- study results: begin (scripts/study.sh --readme writes this block) -->'
END = '<!-- study results: end -->'
SKIPPED = ('smoke',)
ORDER = ('sim1', 'sim2', 'sim2_identification', 'load_sweep', 'terrain_sweep')  # README order


def _identification_line(results, spec) -> str:
    parts = []
    keys = sorted({k for r in results for k in r['metrics'] if k.endswith('g0_median_rel_error')})
    for variant in spec.variants:
        for mode in spec.modes:
            for key in keys:
                s = stats.spread([r['metrics'].get(key, float('nan')) for r in results
                                  if r['mode'] == mode and r['variant'] == variant.name])
                if s.n:
                    parts.append(f'{variant.title}, {mode} {key.rsplit(".", 1)[0]}: '
                                 f'{100 * s.median:.0f} %')
    return ('ĝ0 against the plant\'s truth (median over runs of the median relative error, '
            'first 3 s after each event left out): ' + '; '.join(parts) + '.') if parts else ''


def _sections(block: str) -> Dict[str, List[str]]:
    """The block's lines per study (a section starts at its ``**`name`**`` line)."""
    sections: Dict[str, List[str]] = {}
    current = None
    for line in block.splitlines():
        if line.startswith('**`') and '`**' in line:
            current = line[3:line.index('`**')]
            sections[current] = []
        if current is not None:
            sections[current].append(line)
    return sections


def study_block(root: Path, previous: str = '') -> List[str]:
    """The block's lines; ``previous``: the block as it is (kept for studies without
    results here)."""
    kept = _sections(previous)
    lines = []
    paths = sorted((root / 'config' / 'studies').glob('*.yaml'),
                   key=lambda p: (ORDER.index(p.stem) if p.stem in ORDER else len(ORDER), p.stem))
    for path in paths:
        spec = load_study(path)
        if spec.name in SKIPPED:
            continue
        out = root / 'study' / spec.name
        results = load_results(spec, out)
        if not results and kept.get(spec.name):
            lines += kept[spec.name]
            continue
        total = len(spec.runs())
        report = (f'[report](study/{spec.name}/report.md); '
                  if (out / 'report.md').is_file() else '')
        lines += [f'**`{spec.name}`** — {spec.description}. {report}{len(results)} of '
                  f'{total} runs finished.', '']
        if not results:
            lines += ['Not run yet: `scripts/study.sh ' + spec.name + '`.', '']
            continue
        if spec.claims:                   # a study may only measure, claiming nothing
            lines += ['| claim | variant | metric | A | B | A | B | verdict |',
                      '|---|---|---|---|---|---:|---:|---|']
            for v in verdicts(spec, results):
                d = 2 if not v['metric'].endswith('tracking_rms') else 4
                lines.append(f"| {v['claim']} | {v['variant']} | `{v['metric']}` | "
                             f"`{v['a']}` | `{v['b']}` | "
                             f"{v['a_spread'].describe(d)} | {v['b_spread'].describe(d)} | "
                             f"**{v['paired'].verdict}** ({v['paired'].describe()}) |")
            lines.append('')
        ident = _identification_line(results, spec)
        lines += [ident, ''] if ident else []
    return lines


def rewrite_readme(root: Path) -> Path:
    """Replace the block between the markers of README.md; ValueError if they are missing."""
    path = root / 'README.md'
    text = path.read_text()
    if BEGIN not in text or END not in text:
        raise ValueError(f'{path}: the marker lines of the study block are missing')
    head, rest = text.split(BEGIN, 1)
    previous, tail = rest.split(END, 1)
    path.write_text(head + BEGIN + '\n' + '\n'.join(study_block(root, previous)) + '\n'
                    + END + tail)
    return path
