"""
ROS-free core of torque_calib_ros: the paper's equations, the file formats, the truth model.

Nothing below this package imports rclpy; the nodes and the command line are thin adapters.
"""
