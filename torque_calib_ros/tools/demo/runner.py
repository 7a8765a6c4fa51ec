"""
The demo's run: the node processes on a private domain, the routines, the ~/compute call.

Demo.run starts the sim and the calibrate node, follows the calibration routine, fits,
starts the two estimator nodes, plays the validation routine and returns the figures
(figures.py) of what the recorder heard.
"""
import os
import re
import time

import numpy as np
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from torque_calib_ros.core.calibration.pose_planning import plan_poses
from torque_calib_ros.core.calibration.poses_file import write_poses
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.package_files import bundled_file
from torque_calib_ros.sim.routine import mount_gravity, MOUNT_TILT
from torque_calib_ros.sim.truth import CALIBRATION_BAR
from torque_calib_ros.tools.demo.figures import results
from torque_calib_ros.tools.demo.logs import LogFollower
from torque_calib_ros.tools.demo.processes import NodeProcess, Session
from torque_calib_ros.tools.demo.recorder import Recorder
from torque_calib_ros.tools.demo.settings import (AVERAGE_WINDOW, DemoError, DWELL_TIME, LOAD_KG,
                                                  MOVE_TIME, MOVING_POSES, MOVING_SPEEDS, NODES,
                                                  PROGRESS_EVERY, RAMP_TIME, SERVICE_TIMEOUT,
                                                  STARTUP_TIMEOUT, STILL_TIME, TIME_LIMIT)


class Demo:

    def __init__(self, out_dir, poses_per_load, validation_poses, seed, time_limit, say,
                 moving_poses=MOVING_POSES):
        self.out = out_dir
        self.poses_per_load, self.validation_poses, self.seed = (poses_per_load,
                                                                 validation_poses, seed)
        self.moving_poses = moving_poses
        self.start = time.monotonic()
        self.deadline = self.start + time_limit
        self.say = say
        self.processes = []
        self.calibration_file = os.path.join(out_dir, 'calibration.yaml')
        self.journal_file = os.path.join(out_dir, 'calibration.samples.csv')
        self.poses_file = os.path.join(out_dir, 'poses.yaml')
        self.urdf_file = bundled_file('urdf', 'arm6.urdf')
        self.sensors_file = bundled_file('config', 'sensors.yaml')

    def remaining(self, cap):
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise DemoError('time limit reached')
        return min(cap, left)

    def log(self, text):
        self.say(f'[{time.monotonic() - self.start:6.1f} s] {text}')

    def launch(self, module, name, parameters, ros_args=()):
        process = NodeProcess(module, os.path.join(self.out, f'{name}.log'), parameters,
                              ros_args=('-r', f'__node:={name}', *ros_args))
        self.processes.append(process)
        return process

    def stop_all(self):
        for process in reversed(self.processes):
            process.stop()

    def run(self):
        gravity = list(mount_gravity(MOUNT_TILT))
        self.log(f'mount tilted {MOUNT_TILT:g} deg about base x: the calibrate node gets '
                 f'gravity {np.round(gravity, 4).tolist()} (base coordinates)')
        with Session('demo') as session:
            layout = load_layout(self.sensors_file)
            robot = Robot.from_file(self.urdf_file)
            topics = {name: f'ee_wrench_{name}' for name in NODES}
            recorder = Recorder(session, layout.names, robot.joint_names, topics)
            self.plan(layout, gravity)
            calibrate = self.launch('nodes.calibrate', 'calibrate', {
                'sensors_file': self.sensors_file, 'output_file': self.calibration_file,
                'journal_file': self.journal_file, 'gravity': gravity,
                'still_time': STILL_TIME, 'average_window': AVERAGE_WINDOW,
                'gauge_type': 'joint_state'})
            sim = self.launch('nodes.sim', 'sim', {
                'routine': 'calibration', 'calibrate_node': 'calibrate',
                'mount_tilt': MOUNT_TILT, 'gauge_type': 'joint_state', 'seed': self.seed,
                'poses_per_load': self.poses_per_load, 'move_time': MOVE_TIME,
                'dwell_time': DWELL_TIME, 'validation_poses': self.validation_poses,
                'moving_poses': self.moving_poses, 'moving_speeds': list(MOVING_SPEEDS),
                'ramp_time': RAMP_TIME, 'load_mass': LOAD_KG, 'poses_file': self.poses_file})
            self.calibrate_phase(session, recorder, calibrate)
            calibration = self.compute(session, calibrate)
            estimators = {name: self.launch('nodes.estimator', f'estimator_{name}', {
                'calibration_file': self.calibration_file, 'model': NODES[name][0],
                'dynamics': NODES[name][1], 'exclude_faulty': NODES[name][1] == 'full',
                'gauge_type': 'joint_state'}, ros_args=('-r', f'ee_wrench:={topic}'))
                for name, topic in topics.items()}
            self.estimator_logs = {name: p.log_path for name, p in estimators.items()}
            for process in estimators.values():
                process.wait_for_log('wrench ON the tool', self.remaining(STARTUP_TIMEOUT))
            # Discovery takes a moment: validate once every estimator's output gets here.
            session.spin_until(lambda: all(recorder.heard.values()),
                               self.remaining(STARTUP_TIMEOUT), 'ee_wrench from every estimator')
            self.validate(session, recorder, sim)
            self.stop_all()
        return results(self.urdf_file, calibration, recorder, self.estimator_logs)

    def plan(self, layout, gravity):
        robot = Robot.from_file(self.urdf_file, gravity=gravity)
        plan = plan_poses(robot, layout, 3 * self.poses_per_load, LOAD_KG, CALIBRATION_BAR,
                          seed=self.seed)
        write_poses(self.poses_file, plan, robot, LOAD_KG)
        self.log(f'plan: {len(plan.poses)} poses in {self.poses_file}, weight moved '
                 f'{plan.load_moves} times')

    def calibrate_phase(self, session, recorder, calibrate):
        self.log(f'calibration routine: the {3 * self.poses_per_load} planned static poses '
                 f'(unloaded, then {LOAD_KG:g} kg at two points); the calibrate node '
                 'auto-captures each still period')
        progress = LogFollower(calibrate, r'sample \d+ \(load|load now|resumed')

        def done():
            for line in progress.new_lines():
                text = line.split(']: ', 1)[-1]
                number = re.match(r'sample (\d+)', text)
                if number is None or int(number.group(1)) % PROGRESS_EVERY == 0:
                    self.log(f'calibrate: {text}')
            if not calibrate.alive():
                raise DemoError(f'the calibrate node exited (log: {calibrate.log_path})')
            return 'calibration done' in recorder.routine

        session.spin_until(done, self.remaining(TIME_LIMIT), 'the calibration routine')

    def compute(self, session, calibrate):
        client = session.node.create_client(Trigger, '/calibrate/compute')
        answer = session.call(client, Trigger.Request(), self.remaining(SERVICE_TIMEOUT))
        for line in answer.message.splitlines():
            self.log(f'compute: {line}')
        if not answer.success:
            raise DemoError(f'~/compute refused: {answer.message.splitlines()[0]}')
        calibrate.stop()
        return read_calibration(self.calibration_file)

    def validate(self, session, recorder, sim):
        speeds = ' and '.join(f'{v:g}' for v in MOVING_SPEEDS)
        self.log(f'validation routine: {self.validation_poses} pushes ramped 0 -> 5 N -> 0 '
                 f'on the still tool, then at {speeds} rad/s peak joint speed one sway '
                 f'without contact and {self.moving_poses} with a push each; two estimator '
                 'nodes (dynamics full, static) publish ee_wrench')
        client = session.node.create_client(SetParameters, '/sim/set_parameters')
        request = SetParameters.Request(
            parameters=[Parameter('routine', value='validation').to_parameter_msg()])
        answer = session.call(client, request, self.remaining(SERVICE_TIMEOUT))
        if not all(r.successful for r in answer.results):
            raise DemoError('the sim refused routine:=validation')

        def done():
            if not sim.alive():
                raise DemoError(f'the sim exited (log: {sim.log_path})')
            return 'validation done' in recorder.routine

        session.spin_until(done, self.remaining(TIME_LIMIT), 'the validation routine')
        self.log(f'recorded {len(recorder.truth)} validation ticks')
