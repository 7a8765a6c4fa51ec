"""
Which data judge an identification, and whether they are independent of the fit.

The selection set chooses the model's terms; the report set, which neither fitted nor
chose it, says how good the result is: a second run (identify --validate) or, without one,
the run's last REPORT_SHARE as one contiguous block. A block of a periodic excitation (two
identical periods by default) or a second play of the same trajectory is the training data
again: repeats() says so, and the output says its figures are not independent.
"""
import numpy as np

from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.sensor_model.dynamics_model import FRICTION_VELOCITY, model_name

# The run's last fifth: enough rows for a stable RMS (seconds at hundreds of Hz), and the
# selection keeps most of the run.
REPORT_SHARE = 0.2
# A held-out pose within this of the path the fit saw [rad or m, over all joints], plus half
# a step of that path's sampling, is one the fit saw: a replay's tracking differs by less,
# an independent motion passes that close to another's path at a few poses in a million.
REPEAT_TOLERANCE = 0.01
REPEAT_SHARE = 0.9     # of the held-out poses that close: a repeat
URDF = model_name((), FRICTION_VELOCITY)     # the URDF's model, as the candidates name it
PROBE_ROWS = 200       # held-out poses looked at, evenly spaced
SEEN_ROWS = 20000      # of the path, evenly spaced (the step allowance follows the spacing)
STEP_PERCENTILE = 99.0
CHUNK = 20             # held-out poses per distance block (memory, not result)


def repeats(seen, held):
    """
    Say whether the poses `held` (M, joints) repeat the path `seen` (N, joints) walked.

    -> (True or False, the distance [rad or m] within which REPEAT_SHARE of them lie).
    """
    seen = np.asarray(seen, dtype=float)
    seen = seen[np.unique(np.linspace(0, len(seen) - 1, SEEN_ROWS).astype(int))]
    held = np.asarray(held, dtype=float)
    probe = held[np.unique(np.linspace(0, len(held) - 1, PROBE_ROWS).astype(int))]
    nearest = np.concatenate([
        np.sqrt(np.min(np.sum((block[:, None, :] - seen[None, :, :])**2, axis=2), axis=1))
        for block in np.array_split(probe, max(1, len(probe) // CHUNK))])
    steps = np.linalg.norm(np.diff(seen, axis=0), axis=1) if len(seen) > 1 else np.zeros(1)
    tolerance = REPEAT_TOLERANCE + 0.5 * float(np.percentile(steps, STEP_PERCENTILE))
    distance = float(np.percentile(nearest, 100.0 * REPEAT_SHARE))
    return distance <= tolerance, distance


def report_set(fitter, model, chosen_on, validate):
    """
    Judge the chosen model on the report set: -> (the file's report, lines for the user).

    fitter: model_terms' fits of the run. With `validate` (Run, what it came from) `model`
    is the chosen terms fitted on the whole run, judged on that run; without, it is the
    terms fitted on the rows before `chosen_on`, judged on the rest.
    """
    run = fitter.run
    if validate is None:
        report_run = run.part(slice(chosen_on, len(run)))
        seen, what = run.positions[:chosen_on], (f'the last {100 * REPORT_SHARE:.0f} % of '
                                                 'the run, which neither fitted nor chose it')
        source = {'set': f'last {100 * REPORT_SHARE:.0f} % of the run'}
    else:
        (report_run, source), seen = validate, run.positions
        what = f"{source.get('file', 'the second run')}, a second run"
        source = {'set': 'second run', 'data': source}
    repeated, distance = repeats(seen, report_run.positions)
    everything = slice(0, len(report_run))
    name = model.name
    phantom = {name: force_rms(fitter.phantom(model, everything, report_run)),
               URDF: force_rms(fitter.phantom(None, everything, report_run))}
    torque = {key: fitter.torque_rms(m, report_run) for key, m in ((name, model), (URDF, None))}
    lines = [f'report set: {what} ({len(report_run)} rows):',
             f'  phantom force RMS (per axis) {name} {phantom[name]:.3f} N, the URDF '
             f'{phantom[URDF]:.3f} N']
    for key in (name, URDF):
        lines.append(f'  torque RMS per sensor [N m], {key}: ' + ', '.join(
            f'{s} {v:.3g}' for s, v in torque[key].items()))
    if repeated:
        lines.append(f'warning: the report set repeats the data the model was fitted on '
                     f'({100 * REPEAT_SHARE:.0f} % of its poses within {distance:.3g} rad of '
                     "poses the fit saw: a periodic excitation's later period, or the same "
                     'trajectory played again): its figures are not independent; validate on '
                     'another motion (identify --validate RUN.csv)')
    return dict(source, rows=len(report_run), independent=not repeated, model=name,
                phantom_force_rms=phantom, torque_rms=torque), lines
