"""The demo's table: force errors by phase, offline and over DDS, the phantom force, rates."""
from torque_calib_ros.core.estimation.sample_checks import NOMINAL
from torque_calib_ros.sim.routine import MOVING, STILL
from torque_calib_ros.tools.demo.settings import NODES, OFFLINE

ROW_NAMES = {NOMINAL: 'naive: Ctz x torque about the nominal axis',
             'actual_frame': 'paper: actual sensing frame (eq. 23)',
             'compliance': 'compliance: all 6 coefficients'}


def phase_title(phase):
    return phase if phase == STILL else f'{phase.split()[1]} rad/s'


def node_of(model, dynamics):
    return next((name for name, spec in NODES.items() if spec == (model, dynamics)), None)


def cell(errors, phase, what='rms'):
    value = errors.get(phase, {}).get(what, float('nan'))
    return f'{value:.4f}'


def format_table(result):
    offline, online, cal = result['offline'], result['online'], result['calibration']
    phases = result['phases']
    moving = [p for p in phases if p.startswith(MOVING)]
    head = ''.join(f' {phase_title(p) + " offline":>17} | {"DDS":>7} |' for p in phases)
    rule = ''.join(f' {"-" * 17} | {"-" * 7} |' for _ in phases)
    lines = ['Force RMS (per axis) error [N] against sim/true_wrench: pushes of 0-5 N, still '
             'and while every joint sways (0.3 Hz, peak joint speed in the header), '
             f'{result["ticks"]} ticks '
             f'(calibration: {cal.samples} samples; model chosen by the fit: {cal.model})', '',
             f'| {"model":45} | {"dynamics":8} |{head}',
             f'| {"-" * 45} | {"-" * 8} |{rule}']
    for model, dynamics in OFFLINE:
        node = node_of(model, dynamics)
        cells = ''.join(f' {cell(offline[(model, dynamics)], p):>17} | '
                        f'{cell(online[node], p) if node else "-":>7} |' for p in phases)
        lines.append(f'| {ROW_NAMES[model]:45} | {dynamics:8} |{cells}')
    head = ''.join(f' {phase_title(p) + " offline":>17} | {"DDS":>7} |' for p in moving)
    rule = ''.join(f' {"-" * 17} | {"-" * 7} |' for _ in moving)
    lines += ['', 'Phantom force [N] while moving with no contact at all (force RMS (per axis) '
              'of the estimate, compliance model):', '', f'| {"dynamics":8} |{head}',
              f'| {"-" * 8} |{rule}']
    for dynamics in ('static', 'full'):
        node = node_of('compliance', dynamics)
        cells = ''.join(f' {cell(offline[("compliance", dynamics)], p, "phantom"):>17} | '
                        f'{cell(online[node], p, "phantom") if node else "-":>7} |'
                        for p in moving)
        lines.append(f'| {dynamics:8} |{cells}')
    lines += ['', 'offline = the recorded joint states and gauges replayed in this process '
              "through the estimator node's pipeline, as estimate --bag replays a bag (its "
              'fault monitor reporting only); the same ticks for every column (of '
              f'{result["heard"]} heard).']
    for name in NODES:
        s = result['rates'][name]
        lines.append(f'estimator_{name}: {s["rate"]:.1f} ee_wrench/s for {s["gauge_rate"]:.1f} '
                     f'gauge msgs/s; latency gauge stamp -> ee_wrench here p50 '
                     f'{s["latency_p50"]:.2f} ms, p99 {s["latency_p99"]:.2f} ms')
    for name, count in result.get('faults', {}).items():
        note = ('excluding; a healthy arm should give none' if NODES[name][1] == 'full' else
                'reporting only; static dynamics: the motion reads as faults')
        lines.append(f'estimator_{name}: {count} fault warnings in its log (fault monitor '
                     f'{note})')
    return '\n'.join(lines)
