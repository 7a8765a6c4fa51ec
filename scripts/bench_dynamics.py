"""
Force error on a moving arm by joint-motion source and filter: the table of docs/dynamics.md.

    python scripts/bench_dynamics.py [--out DIR] [--seconds 20]

Calibrates the bundled arm statically, as docs/dynamics.md says, then estimates simulated
recordings (0.3 Hz sinusoids at 0.5 and 1 rad/s peak joint speed, 0-5 N pushes, 1 kHz) with
the v:/a: columns, the v: columns only, positions only and positions from a 17-bit encoder,
differentiated zero-phase (estimate's default) and causally (--causal, as the node), and
with static dynamics. Prints force RMS (per axis) against the truth over all rows and from
1 s on.
"""
import argparse
import contextlib
import io
import pathlib
import sys
import tempfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from torque_calib_ros.core.estimation.estimation_many import force_rms  # noqa: E402
from torque_calib_ros.tools.cli import main as cli  # noqa: E402

URDF, SENSORS = str(ROOT / 'urdf' / 'arm6.urdf'), str(ROOT / 'config' / 'sensors.yaml')
GRAVITY = '0,3.354074,-9.215306'
COMMON = ['--urdf', URDF, '--sensors', SENSORS, '--gravity', GRAVITY]
ENCODER = ['--encoder-step', '4.79e-5', '--encoder-noise', '2e-5']


def run(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli([str(a) for a in argv])
    if code:
        raise SystemExit(f'failed: {" ".join(map(str, argv))}')
    return out.getvalue()


def errors(wrenches, samples, after=1.0):
    """Force RMS (per axis) against the true_* columns: all rows, and from `after` s."""
    w = np.genfromtxt(wrenches, delimiter=',', names=True)
    truth = np.genfromtxt(samples, delimiter=',', names=True)
    e = np.column_stack([w[f'f{c}'] - truth[f'true_f{c}'] for c in 'xyz'])
    late = truth['stamp'] - truth['stamp'][0] >= after
    return force_rms(e), force_rms(e[late])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--out', help='keep the files here (default: a temporary folder)')
    parser.add_argument('--seconds', type=float, default=20.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(args.out or tmp)
        d.mkdir(parents=True, exist_ok=True)
        run(['simulate', *COMMON, '--kind', 'calibration', '--poses', 100,
             '--out', d / 'cal.csv'])
        run(['fit', *COMMON, '--samples', d / 'cal.csv', '--out', d / 'cal.yaml'])
        run(['simulate', *COMMON, '--kind', 'validation', '--poses', 400, '--seed', 2,
             '--out', d / 'still.csv'])
        estimate = ['estimate', '--urdf', URDF, '--calibration', d / 'cal.yaml']
        run([*estimate, '--samples', d / 'still.csv', '--out', d / 'w.csv'])
        still = errors(d / 'w.csv', d / 'still.csv', after=0.0)[0]
        print(f'still: force RMS (per axis) {still:.3f} N (floor 3x: {3 * still:.3f} N)')
        print('force RMS (per axis) [N], all rows / from 1 s on:')
        print('| joint motion | filter | bandwidth | 0.5 rad/s | 1 rad/s |')
        print('|---|---|---|---|---|')
        ticks = int(args.seconds * 1000)
        rows = {}
        for speed in (0.5, 1.0):
            moving = ['simulate', *COMMON, '--kind', 'motion', '--poses', ticks, '--seed', 3,
                      '--peak-speed', speed, '--max-force', 5]
            files = {'v: and a: columns': ([], None), 'v: columns only': ([], 'cut'),
                     'positions only': (['--no-motion-columns'], None),
                     'positions, 17-bit encoder': (['--no-motion-columns', *ENCODER], None)}
            for name, (extra, cut) in files.items():
                path = d / f'{speed}_{len(rows)}.csv'
                run([*moving, *extra, '--out', path])
                if cut:
                    lines = path.read_text().splitlines()
                    head = lines[0].split(',')
                    keep = [k for k, h in enumerate(head) if not h.startswith('a:')]
                    path.write_text('\n'.join(','.join(r.split(',')[k] for k in keep)
                                              for r in lines) + '\n')
                cases = ([('-', '-', [])] if name.startswith('v: and') else
                         [(f, bw, ['--differentiation-bandwidth', bw] + c)
                          for f, c in (('zero-phase', []), ('causal', ['--causal']))
                          for bw in (10, 20, 40)])
                if name.startswith('v: and'):
                    cases.append(('static dynamics', '-', ['--dynamics', 'static']))
                for filt, bw, more in cases:
                    run([*estimate, '--samples', path, '--out', d / 'w.csv', *more])
                    rows.setdefault((name, filt, bw), {})[speed] = errors(d / 'w.csv', path)
        for (name, filt, bw), by_speed in rows.items():
            cells = ' | '.join(f'{by_speed[s][0]:.3f} / {by_speed[s][1]:.3f}' for s in (0.5, 1.0))
            print(f'| {name} | {filt} | {bw} | {cells} |')


if __name__ == '__main__':
    main()
