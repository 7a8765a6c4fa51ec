# Parameters of the estimator node with their defaults (ROS 2 parameter file).
#   ros2 run torque_calib_ros estimator --ros-args --params-file estimator.params.yaml
# or launch/estimator.launch.xml params_file:=... Copy it, keep what you change.
# The published topics also take the standard QoS overrides (read only, set at start):
#   qos_overrides./ee_wrench.publisher.reliability: reliable | best_effort
#   qos_overrides./ee_wrench.publisher.history: keep_last | keep_all
#   qos_overrides./ee_wrench.publisher.depth: 10
# and the same for /ee_wrench_filtered, /estimator/payload and /diagnostics (topic names
# fully qualified: with a namespace, /<ns>/ee_wrench).
/**:
  ros__parameters:
    # URDF XML of the robot. When it and urdf_file are empty, the URDF is taken from the
    # robot_description topic (std_msgs/String, transient local, as robot_state_publisher serves
    # it). (read only)
    robot_description: ''
    # path of the robot URDF, used when robot_description is empty. (read only)
    urdf_file: ''
    # gauge message type on topic gauges: array = std_msgs/Float64MultiArray in the sensor order;
    # joint_state = sensor_msgs/JointState with effort[k] for sensor name[k] (its header stamp is
    # used for pairing). One of: array, joint_state. (read only)
    gauge_type: 'array'
    # gauge samples further than this from the nearest joint state are not used [s]. (range
    # 1e-06..10.0, read only)
    max_sync_error: 0.01
    # calibration YAML written by the calibrate node or `fit` (required). (read only)
    calibration_file: ''
    # frame of the published wrench (header.frame_id; the moment is about its origin): ee = the ee
    # frame of the calibration, base = the robot base frame. One of: ee, base. (read only)
    frame: 'ee'
    # estimation model; empty = the one the calibration chose; nominal = the baseline without the
    # paper (each gauge as Ctz times the torque about its nominal axis). One of: (empty),
    # actual_frame, compliance, nominal. (read only)
    model: ''
    # estimate the force only (3 unknowns, moment published as zero): better conditioned with few
    # sensors. (read only)
    force_only: false
    # subtract the links' own weight (URDF inertials); the default is what the calibration was fit
    # with. (read only)
    # link_gravity: true
    # no output when the last joint state is older than this [s]. (range 0.001..60.0, changeable at
    # run time)
    stale_timeout: 0.1
    # full: the links' (and the payload's) inertial and Coriolis loads from the joint velocities
    # and accelerations are taken out, so a moving arm reads no phantom contact; static: their
    # weight only (exact while still). Without link inertias in the URDF it is static. One of:
    # full, static. (read only)
    dynamics: 'full'
    # bandwidth of the filters that differentiate joint states [Hz]: each stage (acceleration from
    # velocities; velocity from positions when the joint states carry none) delays by 0.32 /
    # bandwidth s. (range 0.01..1000.0, read only)
    differentiation_bandwidth: 40.0
    # how the links' loads meet the gauges in time (core/estimation/momentum.py): inverse_dynamics
    # = the differentiated accelerations, the rest as measured (no delay for a contact, a phantom
    # force in fast moves); consistent = every term through one second-order filter at
    # estimator_bandwidth, the inertial one in momentum form (no acceleration, no lag mismatch);
    # observer = De Luca's first-order momentum observer, gain 2 pi estimator_bandwidth. Each
    # output's measured step delay is on /diagnostics. One of: inverse_dynamics, consistent,
    # observer. (read only)
    estimator: 'inverse_dynamics'
    # bandwidth of the consistent and observer estimators' filter [Hz]: ee_wrench's. (range
    # 0.01..1000.0, read only)
    estimator_bandwidth: 20.0
    # mass of the payload on the tool (gripper, part) [kg]: its weight is taken out of ee_wrench,
    # which is then the contact wrench only. (range 0.0..1000.0, changeable at run time)
    payload_mass: 0.0
    # the payload's centre of mass in the ee frame [x, y, z] [m]. Three finite numbers. (changeable
    # at run time)
    payload_com: [0.0, 0.0, 0.0]
    # ~/identify_payload sets payload_mass and payload_com to what it found. (changeable at run
    # time)
    apply_identified_payload: true
    # ~/identify_payload fits the most recent this many still periods (at least 3 are needed, in
    # different orientations). (range 3..100000, read only)
    identify_periods: 8
    # ~/zero averages the last this many seconds at rest; a still period this long counts for
    # ~/identify_payload [s]. (range 0.01..600.0, read only)
    zero_window: 0.5
    # joints slower than this are still [rad/s]. (range 0.0..100.0, read only)
    still_velocity: 0.01
    # cutoff of the first-order low-pass filter behind ee_wrench_filtered [Hz]. (range
    # 0.01..10000.0, changeable at run time)
    filter_cutoff: 10.0
    # per axis of ee_wrench_filtered [fx, fy, fz, tx, ty, tz] (N, N m): each component's magnitude
    # less this, zero within it; zeros: off. Six non-negative numbers. (read only)
    filter_deadband: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # diagnostics warn when the arm has been still this long [s] and the mean wrench stays
    # rest_check_threshold standard deviations from zero. (range 0.1..3600.0, read only)
    rest_check_time: 3.0
    # the at-rest check's limit, in standard deviations of the wrench (Mahalanobis distance).
    # (range 1.0..1000000.0, read only)
    rest_check_threshold: 5.0
    # leave a sensor the fault monitor names out of the solve while the others determine the
    # wrench; false: report only. (read only)
    exclude_faulty: true
    # samples summed by the residual chi-square test (50 = 0.1 s at 500 Hz). (range 2..100000,
    # read only)
    fault_window: 50
    # an excluded sensor is re-admitted after being in the consistent set (its own residual
    # clear) this long; sooner, after one window, when its own fault was seen to end and the
    # rest need it [s]. (range 0.0..3600.0, read only)
    fault_hold_time: 1.0
    # a gauge unchanged this long while the others change is stuck [s]. (range 0.001..60.0, read
    # only)
    stuck_time: 0.05
    # a one-sample change of one gauge, in noise sigmas, that the others do not share is a jump.
    # (range 1.0..1000000000.0, read only)
    jump_sigma: 30.0
    # unstamped (array) gauges: the residual and jump checks use only samples that arrived at
    # most this long after or before their joint state [s] (stamped ones: those of the same
    # instant or interpolated between two joint states). (range 0.0..1.0, read only)
    fault_sync_tolerance: 0.0005
    # readings beyond the range seen in calibration by this fraction of its span are saturated
    # or absurd. (range 0.0..1000000.0, read only)
    range_margin: 3.0
    # moving arm: the error of the links' inertial and Coriolis loads, as a fraction of them,
    # that the residual and jump checks allow (with the lag of the differentiated joint
    # accelerations); raise it when the URDF's inertias are rough. (range 0.0..10.0, read only)
    fault_dynamics_error: 0.03
