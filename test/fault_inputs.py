"""
Gauge faults as they come on a real arm, for the fault-sequence tests: builders of inputs.

A gauge sticks (a cut wire, a frozen ADC) and comes back, and in the very next sample
another gauge jumps (a knocked connector) or every gauge drifts (temperature); nothing
clean in between. The sizes are in each gauge's own noise, as the monitor sees them.
"""
from conftest import ARM_URDF, SENSORS
import numpy as np

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.monitoring.fault_monitor import FaultMonitor
from torque_calib_ros.sim import routine, truth
from torque_calib_ros.sim.faults import FaultSequence, GaugeFault

RATE = 500.0         # Hz, as the sim
BIAS_SIGMA = 60.0    # a bias jump the residual test names on every sensor but s4
DRIFT_SIGMA = 40.0   # the drift of every gauge the issue measured ~/zero after


def stuck_then_bias(noise, stuck, biased, start, recover):
    """Gauge `stuck` stuck from `start`, moving again at `recover`, as `biased` jumps."""
    return FaultSequence((GaugeFault('stuck', stuck, start, end=recover),
                          GaugeFault('bias', biased, recover, BIAS_SIGMA * noise[biased])))


def drift_of_every_gauge(noise, start, rng):
    """Every gauge's bias jumps by DRIFT_SIGMA of its noise at `start`, random signs."""
    signs = np.sign(rng.normal(size=len(noise)))
    return FaultSequence(tuple(GaugeFault('bias', k, start, DRIFT_SIGMA * noise[k] * s)
                               for k, s in enumerate(signs)))


def simulated_arm():
    """-> (robot, true arm, calibration fitted on 100 poses x 3 loads, pushed routine)."""
    robot = Robot.from_file(ARM_URDF, gravity=routine.mount_gravity(20))
    layout = load_layout(SENSORS)
    rng = np.random.default_rng(0)
    arm = truth.TruthArm(robot, layout, truth.table1_sensors(0.005, rng))
    loads = [(0.0, (0, 0, 0))] + [(0.5, c) for c in truth.CALIBRATION_BAR]
    samples = truth.calibration_samples(arm, truth.random_positions(robot, 100, rng), loads,
                                        rng)
    cal = fit_calibration(robot, layout, samples)
    steps = routine.validation_steps(robot, rng, 40, 5.0, 1.0, 1.0)
    return robot, arm, cal, steps


def replay(setup, seconds, fault=None, settings=None, seed=1, before=None, steps=None):
    """
    Run a FaultMonitor on the pushed arm; -> ([(t, result, q, z, healthy z, true wrench)], est).

    before: called as before(t, estimator, monitor, records) ahead of each sample (a
    ~/zero); steps: the routine, when not the setup's.
    """
    robot, arm, cal, routine_steps = setup
    est = WrenchEstimator(robot, cal)
    monitor = FaultMonitor(est, cal, settings)
    player = routine.RoutinePlayer(steps or routine_steps, np.zeros(6), 0.0)
    rng = np.random.default_rng(seed)
    records = []
    for k in range(int(seconds * RATE)):
        t = k / RATE
        if before is not None:
            before(t, est, monitor, records)
        state = player.state(t)
        z, external = arm.measure(state.positions, wrench_ee=state.wrench, rng=rng)
        faulty = z if fault is None else fault.apply(t, z)
        result = monitor.update(t, faulty, est.linear_system(state.positions, faulty))
        records.append((t, result, state.positions, faulty, z, external))
    return records, est
