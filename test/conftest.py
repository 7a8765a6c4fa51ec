"""Shared fixtures: the bundled robot and sensor layout, and a synthetic truth arm."""
import pathlib

import numpy as np
import pytest

from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.session.pipeline import Pipeline
from torque_calib_ros.sim import truth
from torque_calib_ros.tools.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
ARM_URDF = ROOT / 'urdf' / 'arm6.urdf'
MIXED_AXES_URDF = ROOT / 'test' / 'data' / 'arm6_mixed_axes.urdf'
SENSORS = ROOT / 'config' / 'sensors.yaml'
# 20 deg about base x: every joint axis, the base yaw included, sees gravity torque.
TILT = np.deg2rad(20.0)
TILTED_GRAVITY = (0.0, 9.80665 * np.sin(TILT), -9.80665 * np.cos(TILT))
# Unloaded, then 0.5 kg at the two ends of an L-shaped bar on the tool (tool0 coordinates).
TWO_POINT_LOADS = [(0.0, (0.0, 0.0, 0.0)), (0.5, (0.1, 0.0, 0.03)), (0.5, (0.0, 0.1, 0.03))]


@pytest.fixture(scope='session', autouse=True)
def compiled_kernels():
    """
    Compile the kernels (core.compiled) once, before any test starts a process that uses them.

    A fresh clone has none cached: compiling them inside a node under test would take longer
    than the answers its tests wait for. Compiled here, every later process loads them.
    """
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    arm = truth.TruthArm(robot, load_layout(ROOT / 'config' / 'sensors.yaml'),
                         truth.table1_sensors())
    cal = arm.oracle_calibration()
    for options in ({}, {'force_only': True}):
        estimator = WrenchEstimator(robot, cal, **options)
        estimator.warm_up(calls=0)
        Pipeline(estimator, cal, SegmentRule.of(robot)).rehearse()


@pytest.fixture(scope='session')
def layout():
    return load_layout(SENSORS)


def run_cli(argv, capsys):
    """Run the offline command line in this process: (exit code, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def make_truth_arm(urdf, layout, gravity, seed, axial=0.0, link_gravity=True):
    """Random actual frames; sensors 2 and 7 reversed; axial sensitivity on 3 and 6."""
    robot = Robot.from_file(urdf, gravity=gravity)
    rng = np.random.default_rng(seed)
    sensors = [truth.random_sensor(rng, reversed_gauge=k in (1, 6),
                                   axial=axial if k in (2, 5) else 0.0)
               for k in range(len(layout.sensors))]
    return robot, truth.TruthArm(robot, layout, sensors, link_gravity=link_gravity)
