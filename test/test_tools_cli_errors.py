"""
Bad output paths, seeds and counts: one line naming the argument, exit 2, before any work.

Each case runs the command line in this process and times it: a refusal made at parsing
takes milliseconds, where the work it spares takes seconds (identify 10-25 s).
"""
import errno
import os
import time

from conftest import ARM_URDF, run_cli, SENSORS
import pytest

from torque_calib_ros.core.files import atomic
from torque_calib_ros.tools import arguments
from torque_calib_ros.tools.cli import _parser

EXAMPLE = ARM_URDF.parents[1] / 'config' / 'example'
SAMPLES = EXAMPLE / 'calibration_samples.csv'
# A refusal at parsing: far below the second the cheapest command's work takes.
MAX_REFUSAL_SECONDS = 0.5


def command(name, out, **over):
    """Argv of `name` with valid-looking inputs (never read: the refusal comes first)."""
    args = {
        'fit': {'--urdf': ARM_URDF, '--sensors': SENSORS, '--samples': SAMPLES},
        'estimate': {'--urdf': ARM_URDF, '--calibration': 'cal.yaml', '--samples': SAMPLES},
        'nominal': {'--urdf': ARM_URDF, '--sensors': SENSORS},
        'simulate': {'--urdf': ARM_URDF, '--sensors': SENSORS, '--kind': 'calibration'},
        'plan': {'--urdf': ARM_URDF, '--sensors': SENSORS},
        'identify': {'--urdf': ARM_URDF, '--calibration': 'cal.yaml', '--samples': SAMPLES},
        'report': {'--urdf': ARM_URDF, '--calibration': 'cal.yaml', '--samples': SAMPLES},
    }[name]
    args = {**args, '--out': out, **over}
    return [name] + [str(x) for kv in args.items() for x in kv]


def refused(argv, capsys):
    """Run argv; return (exit code, stdout + stderr, stderr lines, seconds)."""
    start = time.monotonic()
    try:
        code, out, err = run_cli(argv, capsys)
    except SystemExit as stop:       # argparse: a type refused the text
        captured = capsys.readouterr()
        code, out, err = stop.code, captured.out, captured.err
    return code, out + err, err.splitlines(), time.monotonic() - start


def assert_one_line(result, option, problem):
    code, text, lines, seconds = result
    assert code == 2, text
    assert len(lines) == 1 and lines[0].startswith('error: '), text
    assert option in lines[0] and problem in lines[0], text
    assert 'Traceback' not in text
    assert seconds < MAX_REFUSAL_SECONDS, seconds


@pytest.fixture
def bad_paths(tmp_path):
    """Paths no command can write, with what the line says about each."""
    (tmp_path / 'a_file').write_text('x')
    return {'missing folder': (tmp_path / 'missing' / 'out.x', 'does not exist'),
            'under a file': (tmp_path / 'a_file' / 'out.x', 'is not a folder'),
            'a directory': (tmp_path, 'is a directory'),
            'empty': ('', 'an empty path')}


COMMANDS = ('fit', 'estimate', 'nominal', 'simulate', 'plan', 'identify', 'report')


@pytest.mark.parametrize('name', COMMANDS)
@pytest.mark.parametrize('kind', ('missing folder', 'under a file', 'a directory', 'empty'))
def test_bad_out_is_refused_before_any_work(name, kind, bad_paths, capsys):
    path, problem = bad_paths[kind]
    assert_one_line(refused(command(name, path), capsys), '--out', problem)


@pytest.mark.parametrize('argv, option', [
    (['fit', '--urdf', ARM_URDF, '--sensors', SENSORS, '--bag', 'b', '--out', 'OK',
      '--samples-out', 'BAD'], '--samples-out'),
    (['plan', '--excitation', '--urdf', ARM_URDF, '--out', 'OK', '--out-yaml', 'BAD'],
     '--out-yaml'),
])
def test_every_other_output_argument_is_checked(argv, option, bad_paths, tmp_path, capsys):
    bad = str(bad_paths['missing folder'][0])
    argv = [bad if a == 'BAD' else str(tmp_path / 'ok.x') if a == 'OK' else str(a)
            for a in argv]
    assert_one_line(refused(argv, capsys), option, 'does not exist')


def test_the_yaml_named_after_plan_out_is_checked_before_the_optimiser(tmp_path, capsys):
    (tmp_path / 'traj.yaml').mkdir()
    argv = ['plan', '--excitation', '--urdf', ARM_URDF, '--out', tmp_path / 'traj.csv']
    assert_one_line(refused([str(a) for a in argv], capsys), '--out-yaml', 'is a directory')


@pytest.mark.skipif(os.geteuid() == 0, reason='root writes into read-only folders')
@pytest.mark.parametrize('name', COMMANDS)
def test_a_read_only_folder_is_refused(name, tmp_path, capsys):
    folder = tmp_path / 'read_only'
    folder.mkdir()
    folder.chmod(0o555)
    try:
        result = refused(command(name, folder / 'out.x'), capsys)
    finally:
        folder.chmod(0o755)
    assert_one_line(result, '--out', 'is not writable')


@pytest.mark.parametrize('name, option, value, problem', [
    ('simulate', '--seed', '-1', 'a seed must be 0 or more'),
    ('simulate', '--seed', '1.5', "not an integer: '1.5'"),
    ('plan', '--seed', '-1', 'a seed must be 0 or more'),
    ('simulate', '--poses', '0', 'must be 1 or more'),
    ('simulate', '--poses', '-3', 'must be 1 or more'),
    ('plan', '--poses', '0', 'must be 1 or more'),
    ('plan', '--compare-random', '-1', 'must be 0 or more'),
    ('plan', '--harmonics', '0', 'must be 1 or more'),
])
def test_bad_seed_or_count_is_one_line(name, option, value, problem, tmp_path, capsys):
    argv = command(name, tmp_path / 'out.x', **{option: value})
    assert_one_line(refused(argv, capsys), option, problem)
    assert not any(tmp_path.iterdir())


def test_every_output_seed_and_count_argument_has_its_check():
    """A new output, seed or count argument without its check would be a traceback again."""
    subparsers = next(a for a in _parser()._actions if a.dest == 'command')
    for name, parser in subparsers.choices.items():
        for action in parser._actions:
            dest = action.dest
            if dest == 'out' or dest.endswith('_out') or dest.startswith('out_'):
                assert action.type is arguments.output_file, (name, dest)
            if dest == 'seed':
                assert action.type is arguments.random_seed, (name, dest)
            if action.type is int:
                raise AssertionError(f'{name} {dest}: a bare int (give it a count or seed type)')


def test_a_failure_while_writing_names_the_argument(tmp_path, capsys, monkeypatch):
    """The disk fills (or the folder goes) after the check: one line, and no stray file."""
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(atomic.tempfile, 'mkstemp', full)
    code, text, lines, _ = refused(command('nominal', tmp_path / 'cal.yaml'), capsys)
    assert code == 2 and len(lines) == 1 and 'Traceback' not in text, text
    assert lines[0] == (f'error: --out: cannot write {tmp_path / "cal.yaml"}: '
                        'No space left on device')
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize('case, option, problem', [
    ('a file', '--out', 'is a file, not a folder'),
    ('under a file', '--out', 'is not a folder'),
    ('seed', '--seed', 'a seed must be 0 or more'),
    ('poses', '--poses-per-load', 'must be 1 or more'),
    ('validation', '--validation-poses', 'must be 1 or more'),
    ('moving', '--moving-poses', 'must be 1 or more'),
])
def test_the_demo_refuses_bad_arguments_before_it_starts(case, option, problem, bad_paths,
                                                         capsys):
    from torque_calib_ros.tools.demo import command as demo
    a_file = bad_paths['under a file'][0].parent
    value = {'a file': a_file, 'under a file': a_file / 'out', 'seed': -1, 'poses': 0,
             'validation': 0, 'moving': -2}[case]
    start = time.monotonic()
    with pytest.raises(SystemExit) as stop:
        demo.main([option, str(value)])
    captured = capsys.readouterr()
    assert_one_line((stop.value.code, captured.out + captured.err, captured.err.splitlines(),
                     time.monotonic() - start), option, problem)
