# Sensor layout for urdf/arm6.urdf: the layout of the paper (Kim, Park, Song, JMST 2010):
# six joint torque sensors plus two sensors on links.
#
# Schema
#   ee_frame: the URDF frame whose external wrench is calibrated against and estimated (the
#             frame the hanging calibration weight is attached to, and the frame_id of the
#             published wrench).
#   sensors:  list, one entry per torque sensor, in the order of the gauge readings. Each
#             entry has a unique `name` and exactly one of:
#     joint: <URDF joint name>   a joint torque sensor. Its nominal sensing frame is the joint
#                                frame, z along the joint axis as signed in the URDF; it takes
#                                no xyz/rpy.
#     link:  <URDF link name>    a sensor fixed in a link (e.g. a strain-gauge bridge on the
#                                link's tube), with
#       xyz: [x, y, z]           origin of the nominal sensing frame in the link frame [m]
#       rpy: [roll, pitch, yaw]  its orientation in the link frame [rad], URDF convention
#                                (R = Rz(yaw) Ry(pitch) Rx(roll)); the frame's z axis is the
#                                sensing axis (the sensor measures the moment about z).
#   Like the joint frames, these are nominal frames; calibration finds the actual ones.
#
# The two link sensors: the upper arm and the forearm are beams along their link z axis, and
# every joint sensor on them (shoulder_lift, elbow, wrist_1) measures moments about the link y
# axis, i.e. bending in the plane of the arm. The link sensors measure bending about the link
# x axis (rpy pitch = +pi/2 turns z onto +x): out-of-plane bending, which no joint sensor
# measures directly. They sit mid-tube, between the joints at either end of each link.
ee_frame: tool0
sensors:
  - name: s1
    joint: shoulder_pan_joint
  - name: s2
    joint: shoulder_lift_joint
  - name: s3
    joint: elbow_joint
  - name: s4
    joint: wrist_1_joint
  - name: s5
    joint: wrist_2_joint
  - name: s6
    joint: wrist_3_joint
  - name: upper_arm_bend
    link: upper_arm_link
    xyz: [0.0, 0.0, 0.15]
    rpy: [0.0, 1.5708, 0.0]
  - name: forearm_bend
    link: forearm_link
    xyz: [0.0, 0.0, 0.12]
    rpy: [0.0, 1.5708, 0.0]
