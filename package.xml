<?xml version="1.0"?>
<package format="3">
  <name>torque_calib_ros</name>
  <version>0.1.0</version>
  <description>
    Crosstalk calibration of joint and link torque sensors using their actual sensing frames
    (Kim, Park, Song, JMST 2010), and estimation of the external wrench on the tool from the
    calibrated sensors.
  </description>

  <maintainer email="dev@torque-calib.org">torque_calib_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <!-- The dynamics identification's constrained least squares and the excitation planner's
       optimiser (core/identification/): scipy.optimize, in place of hand-written solvers.
       Also the LAPACK that numba's compiled kernels call for their small solves. -->
  <exec_depend>python3-scipy</exec_depend>
  <!-- The estimator's per-sample kernels (kinematics and loads, the rows of A F = y, the
       weighted solve, the change of frame: core/compiled.py), compiled once and cached, so
       that 1 kHz costs a fraction of a core; the batch paths run the same kernels, and the
       calibration fit forms its links' regressor by one
       (core/calibration/regressor_kernels.py). -->
  <exec_depend>python3-numba</exec_depend>
  <!-- The report PNG (report, and ~/compute of the calibrate node); Agg backend, no display. -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- The bag option of `fit` reads mcap and sqlite3 bags with the pure-Python rosbags
       library. It is installed with pip from requirements.txt: no rosdep key for it could be
       confirmed, and an unknown key would make every `rosdep install` fail. Only that option
       imports it. -->
  <!-- Reading samples CSV files (fit, estimate, identify: core/files/samples.py) with pyarrow's
       CSV reader, a seventh of numpy's time on 100 000 rows. Optional: installed with pip
       from requirements.txt, as rosbags: no rosdep key for it could be confirmed (Debian 12
       has no python3-pyarrow). Without it (a colcon and rosdep install) the files are read
       by the row reader, the same numbers, slower. Imported only when a samples file is
       read. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
