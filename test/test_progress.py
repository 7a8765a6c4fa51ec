"""
The long commands say how far they are on a terminal, and nothing into a pipe (issue 28).

The commands run as a user runs them, their stderr a pseudo-terminal (pty) or a pipe: stage
lines with the time, counted stages as one line redrawn with a bar that ends at n/n.
"""
import io
import os
import pathlib
import pty
import re
import subprocess
import sys

import numpy as np

from torque_calib_ros.tools.arguments import BAR, terminal_stages
from torque_calib_ros.tools.commands.estimate import LONG_CSV

ROOT = pathlib.Path(__file__).resolve().parents[1]
ARM_URDF = ROOT / 'urdf' / 'arm6.urdf'
SENSORS = ROOT / 'config' / 'sensors.yaml'
EXAMPLE = ROOT / 'config' / 'example'
TIMEOUT = 240   # s: a command that runs longer fails the test instead of hanging it


class Terminal(io.StringIO):

    def isatty(self):
        return True


def test_a_counted_stage_redraws_one_line_and_a_stage_after_it_starts_a_new_one():
    terminal = Terminal()
    stage = terminal_stages('fit', terminal)
    stage('folds', 0, 4)
    stage('folds', 1, 4)
    stage('the next stage')   # the bar was left open at 1/4: a newline comes first
    stage('fits', 2, 2)
    lines = terminal.getvalue().split('\n')
    assert lines[-1] == ''    # everything ended by a newline
    assert re.fullmatch(r'\rfit: +[0-9.]+ s  folds \[\.{24}\] 0/4\r'
                        r'fit: +[0-9.]+ s  folds \[#{6}\.{18}\] 1/4', lines[0])
    assert re.fullmatch(r'fit: +[0-9.]+ s  the next stage', lines[1])
    assert re.fullmatch(r'\rfit: +[0-9.]+ s  fits \[#{%d}\] 2/2' % BAR, lines[2])
    assert terminal_stages('fit', io.StringIO()) is None


def run(argv, on_terminal):
    """Run `python -m torque_calib_ros argv` with stderr a pty or a pipe: (code, stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if not on_terminal:
        done = subprocess.run([sys.executable, '-m', 'torque_calib_ros', *map(str, argv)],
                              cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
        return done.returncode, done.stderr
    master, slave = pty.openpty()
    process = subprocess.Popen([sys.executable, '-m', 'torque_calib_ros', *map(str, argv)],
                               cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:   # the child closed its end: Linux says EIO
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    code = process.wait(timeout=TIMEOUT)
    # The terminal turns each \n into \r\n: back to what the command wrote.
    return code, b''.join(chunks).decode().replace('\r\n', '\n')


def shown(text):
    """Return what a terminal shows at the end: the last redraw of each line."""
    return [line.split('\r')[-1] for line in text.rstrip('\n').split('\n')]


def test_plan_excitation_counts_its_optimiser_starts_on_a_terminal_only(tmp_path):
    argv = ['plan', '--excitation', '--urdf', ARM_URDF, '--budget', 2,
            '--out', tmp_path / 't.csv']
    code, err = run(argv, on_terminal=True)
    assert code == 0, err
    lines = shown(err)
    assert re.fullmatch(r'plan: +[0-9.]+ s  \d+ random trajectories within the limits',
                        lines[0]), lines
    last = re.fullmatch(r'plan: +[0-9.]+ s  optimising the condition within 2 s \(best '
                        r'([0-9.e+]+)\) \[#{%d}\] (\d+)/(\d+)' % BAR, lines[1])
    assert last and last.group(2) == last.group(3), lines
    assert run(argv, on_terminal=False) == (0, '')


def test_estimate_of_a_large_file_says_its_stages_on_a_terminal_only(tmp_path):
    cal = tmp_path / 'cal.yaml'
    code, err = run(['fit', '--urdf', ARM_URDF, '--sensors', SENSORS, '--samples',
                     EXAMPLE / 'calibration_samples.csv', '--gravity=0,-3.354072,-9.215237',
                     '--out', cal], on_terminal=False)
    assert code == 0, err
    # The example's rows again and again, past estimate's threshold of a long file.
    text = (EXAMPLE / 'validation_samples.csv').read_text().splitlines()
    head, rows = text[0], text[1:]
    stamp = head.split(',').index('stamp')
    lines, k = [head], 0
    size = len(head)
    while size <= LONG_CSV:
        for row in rows:
            fields = row.split(',')
            fields[stamp] = repr(float(k))   # still poses 1 s apart, as the example's
            lines.append(','.join(fields))
            size += len(lines[-1]) + 1
            k += 1
    big = tmp_path / 'big.csv'
    big.write_text('\n'.join(lines) + '\n')
    argv = ['estimate', '--urdf', ARM_URDF, '--calibration', cal, '--samples', big,
            '--out', tmp_path / 'w.csv']
    code, err = run(argv, on_terminal=True)
    assert code == 0, err
    stages = [re.sub(r'^estimate: +[0-9.]+ s  ', '', line) for line in shown(err)]
    assert stages == [f'reading {big}', f'{k} rows: the joint motion, then the wrench of each',
                      f'writing {tmp_path / "w.csv"}'], stages
    assert run(argv, on_terminal=False) == (0, '')
    # A small file says nothing, even on a terminal.
    small = ['estimate', '--urdf', ARM_URDF, '--calibration', cal, '--samples',
             EXAMPLE / 'validation_samples.csv', '--out', tmp_path / 'small.csv']
    assert run(small, on_terminal=True) == (0, '')
    assert np.loadtxt(tmp_path / 'w.csv', delimiter=',', skiprows=1).shape[0] == k


def test_identify_counts_its_candidate_fits_on_a_terminal_only(tmp_path):
    gravity = '--gravity=0,-3.354072,-9.215237'
    sim = ['simulate', '--urdf', ARM_URDF, '--sensors', SENSORS, gravity]
    for argv in ([*sim, '--kind', 'calibration', '--out', tmp_path / 'cal.csv'],
                 ['fit', '--urdf', ARM_URDF, '--sensors', SENSORS, gravity, '--samples',
                  tmp_path / 'cal.csv', '--out', tmp_path / 'cal.yaml'],
                 [*sim, '--kind', 'motion', '--poses', 3000, '--seed', 2, '--coulomb-nm', 0.5,
                  '--max-force', 0, '--rate', 500, '--peak-speed', 1.5,
                  '--out', tmp_path / 'run.csv']):
        code, err = run(argv, on_terminal=False)
        assert code == 0, err
    argv = ['identify', '--urdf', ARM_URDF, '--calibration', tmp_path / 'cal.yaml',
            '--samples', tmp_path / 'run.csv', '--out', tmp_path / 'dyn.yaml']
    code, err = run(argv, on_terminal=True)
    assert code == 0, err
    stages = [re.sub(r'^identify: +[0-9.]+ s  ', '', line) for line in shown(err)]
    bar = '[' + '#' * BAR + ']'
    assert stages[0] == f'candidate models, each fitted on both 60 % parts {bar} 4/4', stages
    # Friction is chosen on this arm: its widths are the second counted stage.
    assert stages[1] == f'friction widths, each fitted on both 60 % parts {bar} 3/3', stages
    assert [s.split(' ')[0] for s in stages[2:]] == ['fitting', 'judging'], stages
    # Every redraw of the first line counts up, 0 to 4.
    draws = err.split('\n')[0].split('\r')[1:]
    assert [re.search(r'(\d)/4$', d).group(1) for d in draws] == list('01234')
    assert run(argv, on_terminal=False) == (0, '')
