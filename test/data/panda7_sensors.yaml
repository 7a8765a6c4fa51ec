# Sensor layout for test/data/panda7.urdf: one torque sensor per arm joint (as on a Panda).
# The gripper has its own driver, so joint states carry no finger joints: they are locked at
# the opening the gripper holds during calibration [m].
ee_frame: panda_hand_tcp
locked_joints:
  panda_finger_joint1: 0.04
  panda_finger_joint2: 0.04
sensors:
  - name: tau1
    joint: panda_joint1
  - name: tau2
    joint: panda_joint2
  - name: tau3
    joint: panda_joint3
  - name: tau4
    joint: panda_joint4
  - name: tau5
    joint: panda_joint5
  - name: tau6
    joint: panda_joint6
  - name: tau7
    joint: panda_joint7
