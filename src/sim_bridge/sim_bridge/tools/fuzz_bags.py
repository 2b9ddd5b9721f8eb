"""Seeded fuzzer: corrupt copies of a valid bag, fed to every user command that reads bags.

usage: python -m sim_bridge.tools.fuzz_bags [--bag BAG --scenario NAME] [--seed S]
       [--count N] [--time-limit S] [--timeout S] [--kinds K ...] [--commands C ...]
       [--jobs J] [--domain-id D] [--work-dir DIR] [--keep]

Without --bag a short lockstep run is recorded first (``launch_formation.sh quick
--duration 2``). Each corruption kind (truncation at random offsets in the header, in a
chunk, before the footer or anywhere; flipped bytes; metadata.yaml missing, garbage or
disagreeing with the file; an empty .mcap; a directory that is not a bag; a path that
does not exist) makes ``--count`` copies (the deterministic kinds one), and every command
(bag_info.sh, bag_info.sh --recover, play_bag.sh, plot_bag.sh, replay_check.sh) runs on
each, with a timeout. An outcome is

- ``clear error``: the command's error exit code, no traceback, the message names the bag;
- ``recovered``: exit 0, and the output says what was read around (warning, truncated,
  skipped), or the result equals the valid bag's (and a recovered bag holds the original's
  messages, byte for byte: the exact prefix before a cut);
- ``crash``: anything else: a traceback, a timeout, another exit code, a changed source
  bag, an error that does not name the bag, or exit 0 with silently wrong data.

The table (per command and kind: tried / clear error / recovered / crash) and each crash
are printed; the exit code is 1 when there is a crash. The corruptions and the outcome
rules are plain functions (no rclpy), so the test suite runs the same fuzz in-process.
"""
from __future__ import annotations

import argparse
import contextlib
import copy
import hashlib
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import yaml

MAGIC = b'\x89MCAP0\r\n'
_PREFIX = struct.Struct('<BQ')
OP_HEADER, OP_FOOTER, OP_CHUNK, OP_DATA_END = 0x01, 0x02, 0x06, 0x0F
DAMAGE_WORDS = re.compile(r'warning|truncated|skipped|disagrees|corrupt|damage|'
                          r'no metadata\.yaml', re.IGNORECASE)
TRACEBACK = 'Traceback (most recent call last)'


# ------------------------------------------------------------------ file layout
@dataclass
class McapLayout:
    """Byte offsets of a valid .mcap's top-level records (where to aim a corruption)."""
    size: int
    header_end: int
    chunks: List[tuple]            # (start, end) of each chunk record
    data_end: int                  # offset of the DataEnd record
    footer: int                    # offset of the Footer record


def mcap_layout(data: bytes) -> McapLayout:
    """Walk the top-level records of a valid MCAP file's bytes."""
    offset, header_end, chunks, data_end, footer = len(MAGIC), None, [], None, None
    while offset + _PREFIX.size <= len(data):
        opcode, length = _PREFIX.unpack_from(data, offset)
        end = offset + _PREFIX.size + length
        if opcode == OP_HEADER:
            header_end = end
        elif opcode == OP_CHUNK:
            chunks.append((offset, end))
        elif opcode == OP_DATA_END:
            data_end = offset
        elif opcode == OP_FOOTER:
            footer = offset
            break
        offset = end
    if None in (header_end, data_end, footer):
        raise ValueError('not a complete MCAP file: the fuzzer needs a valid bag to start from')
    return McapLayout(len(data), header_end, chunks, data_end, footer)


# ------------------------------------------------------------------ corruptions
@dataclass
class Target:
    """A corrupted copy: the path to give the commands and what was done to it."""
    path: Path
    description: str
    cut_at: Optional[int] = None       # truncation offset into the .mcap, when truncated


def _mcap_of(bag: Path) -> Path:
    return sorted(bag.glob('*.mcap'))[0]


def _cut(bag: Path, rng: random.Random, low: int, high: int, where: str) -> Target:
    mcap = _mcap_of(bag)
    data = mcap.read_bytes()
    cut = rng.randrange(max(0, low), max(low + 1, min(high, len(data))))
    mcap.write_bytes(data[:cut])
    return Target(bag, f'{where}: cut at byte {cut} of {len(data)}', cut)


def truncate_header(bag, rng):
    layout = mcap_layout(_mcap_of(bag).read_bytes())
    return _cut(bag, rng, 0, layout.header_end, 'inside the magic or header')


def truncate_chunk(bag, rng):
    layout = mcap_layout(_mcap_of(bag).read_bytes())
    start, end = rng.choice(layout.chunks)
    return _cut(bag, rng, start + 1, end, f'inside the chunk at byte {start}')


def truncate_before_footer(bag, rng):
    layout = mcap_layout(_mcap_of(bag).read_bytes())
    if rng.random() < 0.3:
        return _cut(bag, rng, layout.footer, layout.footer + 1, 'just before the footer')
    return _cut(bag, rng, layout.data_end, layout.size, 'in the summary, footer or end magic')


def truncate_anywhere(bag, rng):
    return _cut(bag, rng, 1, _mcap_of(bag).stat().st_size, 'anywhere')


def flip_bytes(bag, rng):
    mcap = _mcap_of(bag)
    data = bytearray(mcap.read_bytes())
    offsets = sorted(rng.randrange(len(data)) for _ in range(rng.randint(1, 4)))
    for offset in offsets:
        data[offset] ^= rng.randint(1, 255)
    mcap.write_bytes(bytes(data))
    return Target(bag, f'flipped bytes at {offsets} of {len(data)}')


def _edit_metadata(bag: Path, edit: Callable[[dict, random.Random], str], rng) -> str:
    path = bag / 'metadata.yaml'
    document = yaml.safe_load(path.read_text())
    info = document['rosbag2_bagfile_information']
    what = edit(info, rng)
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return what


def metadata_missing(bag, rng):
    (bag / 'metadata.yaml').unlink()
    return Target(bag, 'metadata.yaml removed')


def metadata_counts(bag, rng):
    def edit(info, rng):
        entry = rng.choice(info['topics_with_message_count'])
        delta = rng.choice([-1, 1, 7, 1000])
        entry['message_count'] = max(0, entry['message_count'] + delta)
        info['message_count'] += delta
        return f'{entry["topic_metadata"]["name"]} count {delta:+d}'
    return Target(bag, 'metadata.yaml: ' + _edit_metadata(bag, edit, rng))


def metadata_topic_missing(bag, rng):
    def edit(info, rng):
        entries = info['topics_with_message_count']
        gone = entries.pop(rng.randrange(len(entries)))
        return f'{gone["topic_metadata"]["name"]} not listed'
    return Target(bag, 'metadata.yaml: ' + _edit_metadata(bag, edit, rng))


def metadata_topic_extra(bag, rng):
    def edit(info, rng):
        entry = copy.deepcopy(rng.choice(info['topics_with_message_count']))
        entry['topic_metadata']['name'] = f'/ghost_{rng.randrange(1000)}'
        info['topics_with_message_count'].append(entry)
        return f'extra topic {entry["topic_metadata"]["name"]}'
    return Target(bag, 'metadata.yaml: ' + _edit_metadata(bag, edit, rng))


def metadata_types(bag, rng):
    def edit(info, rng):
        entry = rng.choice(info['topics_with_message_count'])
        entry['topic_metadata']['type'] = rng.choice(
            ['std_msgs/msg/String', 'nope_msgs/msg/Thing', 'not a type', ''])
        return f'{entry["topic_metadata"]["name"]} type {entry["topic_metadata"]["type"]!r}'
    return Target(bag, 'metadata.yaml: ' + _edit_metadata(bag, edit, rng))


def metadata_file_name(bag, rng):
    def edit(info, rng):
        wrong = rng.choice(['other_0.mcap', 'bag_1.mcap', '../bag_0.mcap', 'bag_0.db3'])
        info['relative_file_paths'] = [wrong]
        for entry in info.get('files', []):
            entry['path'] = wrong
        return f'lists {wrong}'
    return Target(bag, 'metadata.yaml: ' + _edit_metadata(bag, edit, rng))


def metadata_garbage(bag, rng):
    path = bag / 'metadata.yaml'
    text = path.read_bytes()
    choice = rng.randrange(4)
    if choice == 0:
        garbage = bytes(rng.randrange(256) for _ in range(rng.randint(1, 300)))
        what = 'random bytes'
    elif choice == 1:
        cut = rng.randrange(len(text))
        garbage, what = text[:cut], f'cut at byte {cut}'
    elif choice == 2:
        garbage, what = b'- just\n- a list\n', 'a YAML list'
    else:
        garbage, what = b'rosbag2_bagfile_information: {version: 9, files: [unbalanced\n', \
            'unbalanced YAML'
    path.write_bytes(garbage)
    return Target(bag, f'metadata.yaml garbage: {what}')


def metadata_version(bag, rng):
    value = rng.choice([99, 'nine', None, 0, -3, 9.5, [9]])

    def edit(info, rng):
        if value is None:
            del info['version']
            return 'no version'
        info['version'] = value
        return f'version {value!r}'
    return Target(bag, 'metadata.yaml: ' + _edit_metadata(bag, edit, rng))


def empty_mcap(bag, rng):
    _mcap_of(bag).write_bytes(b'')
    return Target(bag, 'the .mcap file is empty (0 bytes)')


def not_a_bag(bag, rng):
    shutil.rmtree(bag)
    bag.mkdir()
    (bag / 'notes.txt').write_text('not a bag\n')
    (bag / 'data.csv').write_text('t,x\n0,1\n')
    return Target(bag, 'a directory with no bag in it')


def missing_path(bag, rng):
    shutil.rmtree(bag)
    return Target(bag, 'the path does not exist')


# name -> (make, varies with the seed): a fixed corruption is tried once.
KINDS: Dict[str, tuple] = {
    'truncate-header': (truncate_header, True),
    'truncate-chunk': (truncate_chunk, True),
    'truncate-before-footer': (truncate_before_footer, True),
    'truncate-anywhere': (truncate_anywhere, True),
    'flip-bytes': (flip_bytes, True),
    'metadata-missing': (metadata_missing, False),
    'metadata-counts': (metadata_counts, True),
    'metadata-topic-missing': (metadata_topic_missing, True),
    'metadata-topic-extra': (metadata_topic_extra, True),
    'metadata-types': (metadata_types, True),
    'metadata-file-name': (metadata_file_name, True),
    'metadata-garbage': (metadata_garbage, True),
    'metadata-version': (metadata_version, True),
    'empty-mcap': (empty_mcap, False),
    'not-a-bag': (not_a_bag, False),
    'missing-path': (missing_path, False),
}


def make_targets(valid_bag: Path, work: Path, kinds: Sequence[str], count: int,
                 seed: int) -> List[tuple]:
    """[(kind, index, Target)]: corrupted copies of valid_bag under work (seeded)."""
    targets = []
    for kind in kinds:
        make, varies = KINDS[kind]
        for index in range(count if varies else 1):
            rng = random.Random(f'{seed}:{kind}:{index}')
            bag = work / f'{kind}-{index}' / 'bag'
            shutil.copytree(valid_bag, bag)
            overrides = valid_bag.parent / 'launch_overrides.yaml'   # replay reads it
            if overrides.is_file():
                shutil.copy(overrides, bag.parent)
            targets.append((kind, index, make(bag, rng)))
    return targets


# ------------------------------------------------------------------ commands
@dataclass
class RunResult:
    """What one command run gave: exit code (None: timed out) and all its output."""
    code: Optional[int]
    output: str
    seconds: float = 0.0


@dataclass
class Command:
    """One user command: how to run it on a bag, its error exit code, and what of its
    result is compared with the valid bag's (``extract``: output, out dir -> value)."""
    name: str
    run: Callable[[Path, Path, float], RunResult]       # (bag, out dir, timeout)
    error_code: int
    extract: Callable[[str, Path], object]


def _messages_line(output, _out):
    match = re.search(r'^Messages:\s+(\d+)', output, re.MULTILINE)
    return int(match.group(1)) if match else None


def _played(output, _out):
    match = re.search(r'played (\d+) messages', output)
    return int(match.group(1)) if match else None


def _metrics(output, out):
    path = out / 'plot' / 'metrics.csv'
    if not path.is_file():
        return None
    rows = path.read_text().splitlines()
    return [row.split(',', 1)[1] if ',' in row else row for row in rows]   # minus the path


def _replay_verdict(output, _out):
    lines = [ln for ln in output.splitlines() if ln.startswith(('OK:', 'MISMATCH', 'FAIL'))]
    return lines[-1] if lines else None


def _recovered(output, out):
    return out / 'recovered'


def run_process(argv: Sequence[str], timeout: float, env=None) -> RunResult:
    """Run argv in its own process group; kill that group (ours) on timeout."""
    start = time.monotonic()
    proc = subprocess.Popen(list(argv), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, env=env, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        code = None
    return RunResult(code, out.decode('utf-8', errors='replace'), time.monotonic() - start)


def script_commands(repo: Path, scenario: str, env: dict) -> Dict[str, Command]:
    """The four user scripts (and bag_info's --recover), as run by a person."""
    s = repo / 'scripts'

    def runner(argv_of):
        return lambda bag, out, timeout: run_process(argv_of(bag, out), timeout, env)
    return {
        'bag_info': Command('bag_info', runner(lambda b, o: [s / 'bag_info.sh', b]), 1,
                            _messages_line),
        'recover': Command('recover', runner(
            lambda b, o: [s / 'bag_info.sh', b, '--recover', o / 'recovered']), 1, _recovered),
        'play_bag': Command('play_bag', runner(
            lambda b, o: [s / 'play_bag.sh', b, '--rate', '20']), 2, _played),
        'plot_bag': Command('plot_bag', runner(
            lambda b, o: [s / 'plot_bag.sh', b, '--out', o / 'plot']), 2, _metrics),
        'replay_check': Command('replay_check', runner(
            lambda b, o: [s / 'replay_check.sh', b, '--scenario', scenario, '--quiet']), 2,
            _replay_verdict),
    }


# ------------------------------------------------------------------ outcomes
@dataclass
class Outcome:
    kind: str
    command: str
    verdict: str              # 'clear error', 'recovered' or 'crash'
    reason: str
    target: str
    seconds: float = 0.0


def _bag_messages(path):
    from sim_bridge.bag.reader import open_bag
    return [(m.topic, m.log_time_ns, bytes(m.data)) for m in open_bag(path).messages()]


def check_recovered_bag(recovered: Path, original: List[tuple], target: Target) -> str:
    """'' if a recovered bag is complete and holds only the original's messages, in
    order, bytes equal (for a cut: exactly a prefix); else what is wrong."""
    from sim_bridge.bag.reader import open_bag
    try:
        bag = open_bag(recovered)
        got = [(m.topic, m.log_time_ns, bytes(m.data)) for m in bag.messages()]
    except Exception as exc:  # noqa: BLE001 - any failure here is the finding
        return f'the recovered bag does not open: {exc}'
    if not bag.complete:
        return 'the recovered bag is not complete'
    if target.cut_at is not None:
        return '' if got == original[:len(got)] else \
            'the recovered bag is not a prefix of the original'
    position = 0
    for message in got:                         # a subsequence: damaged parts left out
        while position < len(original) and original[position] != message:
            position += 1
        if position == len(original):
            return 'the recovered bag holds a message the original does not have (there)'
        position += 1
    return ''


def classify(command: Command, kind: str, target: Target, result: RunResult,
             baseline: object, changed: bool, out: Path,
             original: Optional[List[tuple]] = None) -> Outcome:
    """The outcome of one run on a corrupted copy (see the module docstring)."""
    def outcome(verdict, reason):
        return Outcome(kind, command.name, verdict, reason, target.description, result.seconds)
    text = result.output
    if changed:
        return outcome('crash', 'the command changed the bag it read')
    if result.code is None:
        return outcome('crash', f'no answer within the timeout ({result.seconds:.0f} s)')
    if TRACEBACK in text:
        last = [ln for ln in text.splitlines() if ln.strip()][-1]
        return outcome('crash', f'traceback: {last[:160]}')
    if result.code != 0:
        if result.code != command.error_code:
            return outcome('crash', f'exit code {result.code}, not the error code '
                                    f'{command.error_code}: {text.strip()[-200:]}')
        if str(target.path) not in text:
            return outcome('crash', f'the error does not name the bag: {text.strip()[-200:]}')
        first = next((ln for ln in text.splitlines() if str(target.path) in ln), '')
        return outcome('clear error', first.strip()[:200])
    value = command.extract(text, out)
    if command.name == 'recover':
        problem = check_recovered_bag(value, original or [], target)
        if problem:
            return outcome('crash', problem)
        return outcome('recovered', 'recovered bag checked against the original')
    mentioned = DAMAGE_WORDS.search(text)
    if value == baseline:
        return outcome('recovered', 'same result as the valid bag'
                       + (' (damage reported)' if mentioned else ''))
    if not mentioned:
        return outcome('crash', f'exit 0 with a different result and no word of damage: '
                                f'{value!r:.80} instead of {baseline!r:.80}')
    if isinstance(baseline, int) and (value is None or value > baseline):
        return outcome('crash', f'reports {value} messages, the valid bag has {baseline}')
    return outcome('recovered', f'read around the damage ({mentioned.group(0)})')


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    if path.is_dir():
        for f in sorted(path.rglob('*')):
            if f.is_file():
                h.update(f.name.encode() + f.read_bytes())
    elif path.exists():
        h.update(path.read_bytes())
    return h.hexdigest()


# ------------------------------------------------------------------ the fuzz run
@dataclass
class FuzzReport:
    outcomes: List[Outcome] = field(default_factory=list)
    not_run: int = 0
    baseline_failures: Dict[str, str] = field(default_factory=dict)

    @property
    def crashes(self) -> List[Outcome]:
        return [o for o in self.outcomes if o.verdict == 'crash']

    def table(self) -> str:
        """Per command x kind: tried / clear error / recovered / crash."""
        rows = {}
        for o in self.outcomes:
            row = rows.setdefault((o.command, o.kind), [0, 0, 0, 0])
            row[0] += 1
            row[1 + ('clear error', 'recovered', 'crash').index(o.verdict)] += 1
        lines = [f'{"command":<13} {"corruption":<23} {"tried":>5} {"clear error":>11} '
                 f'{"recovered":>9} {"crash":>5}']
        totals = [0, 0, 0, 0]
        for (command, kind), row in rows.items():
            lines.append(f'{command:<13} {kind:<23} {row[0]:>5} {row[1]:>11} {row[2]:>9} '
                         f'{row[3]:>5}')
            totals = [a + b for a, b in zip(totals, row)]
        lines.append(f'{"total":<37} {totals[0]:>5} {totals[1]:>11} {totals[2]:>9} '
                     f'{totals[3]:>5}')
        return '\n'.join(lines)


def fuzz(valid_bag: Path, commands: Dict[str, Command], work: Path, kinds: Sequence[str],
         count: int, seed: int, timeout: float, time_limit: float, jobs: int = 1,
         progress: Optional[Callable[[str], None]] = None) -> FuzzReport:
    """Run every command on every corrupted copy; runs still queued at time_limit are
    not started (counted in not_run)."""
    deadline = time.monotonic() + time_limit
    report = FuzzReport()
    baselines = {}
    for name, command in commands.items():
        out = work / 'baseline' / name
        out.mkdir(parents=True)
        result = command.run(valid_bag, out, timeout)
        if result.code != 0 or TRACEBACK in result.output:
            report.baseline_failures[name] = f'exit {result.code}: {result.output[-400:]}'
            continue
        baselines[name] = command.extract(result.output, out)
    original = _bag_messages(valid_bag)
    targets = make_targets(valid_bag, work / 'copies', kinds, count, seed)
    tasks = [(kind, index, target, name) for kind, index, target in targets
             for name in commands if name in baselines]

    def one(task):
        kind, index, target, name = task
        if time.monotonic() > deadline:
            return None
        out = work / 'out' / f'{kind}-{index}-{name}'
        out.mkdir(parents=True)
        before = _digest(target.path)
        result = commands[name].run(target.path, out, timeout)
        (out / 'output.txt').write_text(result.output)
        changed = _digest(target.path) != before
        outcome = classify(commands[name], kind, target, result, baselines[name], changed,
                           out, original)
        if progress:
            progress(f'{outcome.verdict:<11} {name:<12} {kind:<22} {result.seconds:5.1f} s  '
                     f'{target.description}')
        return outcome

    if jobs <= 1:                    # in this thread: in-process nodes need the main one
        results = [one(task) for task in tasks]
    else:
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(one, tasks))
    for outcome in results:
        if outcome is None:
            report.not_run += 1
        else:
            report.outcomes.append(outcome)
    return report


def record_base_bag(repo: Path, run_dir: Path, env: dict, timeout: float) -> Path:
    """A short real run's bag (launch_formation.sh quick --duration 2)."""
    result = run_process([repo / 'scripts' / 'launch_formation.sh', 'quick', '--duration',
                          '2', '--no-plots', '--quiet', '--run-dir', run_dir], timeout, env)
    if result.code != 0:
        raise RuntimeError(f'recording the base bag failed (exit {result.code}):\n'
                           f'{result.output[-2000:]}')
    return run_dir / 'bag'


def parse_args(argv):
    p = argparse.ArgumentParser(prog='fuzz_bags', description=__doc__.split('\n')[0])
    p.add_argument('--bag', type=Path, help='a valid bag of a lockstep run (default: record '
                   'a 2 s run of the quick scenario)')
    p.add_argument('--scenario', default='quick', help="the bag's scenario, for "
                   'replay_check (default quick)')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--count', type=int, default=2, help='copies per seeded kind (default 2)')
    p.add_argument('--time-limit', type=float, default=900.0,
                   help='start no run after this many seconds (default 900)')
    p.add_argument('--timeout', type=float, default=90.0, help='per run [s] (default 90)')
    p.add_argument('--kinds', nargs='+', choices=sorted(KINDS), default=list(KINDS))
    p.add_argument('--commands', nargs='+', default=None,
                   help='bag_info recover play_bag plot_bag replay_check (default: all)')
    p.add_argument('--jobs', type=int, default=2, help='runs at once (default 2)')
    p.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', 62)),
                   help='ROS_DOMAIN_ID for the players and replays (default $ROS_DOMAIN_ID '
                   'or 62)')
    p.add_argument('--work-dir', type=Path, help='keep the copies and outputs here')
    p.add_argument('--keep', action='store_true', help='do not delete the work directory')
    args = p.parse_args(argv)
    if args.count < 1 or args.jobs < 1 or args.timeout <= 0 or args.time_limit <= 0:
        p.error('--count and --jobs must be >= 1, --timeout and --time-limit > 0')
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    repo = Path(os.environ.get('REPO_ROOT', Path(__file__).resolve().parents[4]))
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    work = args.work_dir or Path(tempfile.mkdtemp(prefix='fuzz-bags-'))
    work.mkdir(parents=True, exist_ok=True)
    if any(work.iterdir()):
        print(f'fuzz_bags: {work} is not empty; give an empty or new --work-dir',
              file=sys.stderr)
        return 2
    commands = script_commands(repo, args.scenario, env)
    unknown = set(args.commands or ()) - set(commands)
    if unknown:
        print(f'fuzz_bags: unknown commands {sorted(unknown)} (have {sorted(commands)})',
              file=sys.stderr)
        return 2
    if args.commands:
        commands = {n: c for n, c in commands.items() if n in args.commands}
    try:
        bag = args.bag.resolve() if args.bag else record_base_bag(repo, work / 'run', env, 300)
        print(f'fuzz_bags: seed {args.seed}, count {args.count}, base bag {bag}, '
              f'work dir {work}', flush=True)
        report = fuzz(bag, commands, work, args.kinds, args.count, args.seed, args.timeout,
                      args.time_limit, args.jobs, progress=lambda s: print(s, flush=True))
    except (RuntimeError, ValueError, OSError) as exc:
        print(f'fuzz_bags: {exc}', file=sys.stderr)
        return 2
    for name, why in report.baseline_failures.items():
        print(f'fuzz_bags: {name} failed on the valid bag, not fuzzed: {why}')
    print()
    print(report.table())
    if report.not_run:
        print(f'{report.not_run} runs not started (--time-limit {args.time_limit:g} s)')
    for o in report.crashes:
        print(f'CRASH {o.command} {o.kind} ({o.target}): {o.reason}')
    if not (args.keep or args.work_dir):
        shutil.rmtree(work, ignore_errors=True)
    return 1 if report.crashes or report.baseline_failures else 0


if __name__ == '__main__':
    sys.exit(main())
