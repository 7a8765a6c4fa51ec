# Parameters of the calibrate node with their defaults (ROS 2 parameter file).
#   ros2 run torque_calib_ros calibrate --ros-args --params-file calibrate.params.yaml
# or launch/calibrate.launch.xml params_file:=... Copy it, keep what you change;
# sensors_file is required.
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
    # sensor layout YAML (required; e.g. the package's config/sensors.yaml for the bundled arm).
    # (read only)
    sensors_file: ''
    # where ~/compute writes the calibration (atomically). (read only)
    output_file: 'calibration.yaml'
    # samples CSV, appended and flushed per sample and resumed on restart; empty = beside
    # output_file (<output>.samples.csv). (read only)
    journal_file: ''
    # the known weight on the tool now [kg] (0 = unloaded); each sample records the value in force
    # when taken. (range 0.0..1000.0, changeable at run time)
    load_mass: 0.0
    # its centre of mass in the ee frame [x, y, z] [m]. Three finite numbers. (changeable at run
    # time)
    load_com: [0.0, 0.0, 0.0]
    # gravity in base coordinates [m/s^2]: not straight down when the base is mounted tilted (the
    # sim logs its value). (read only)
    gravity: [0.0, 0.0, -9.80665]
    # model ~/compute chooses: auto picks the one with the lower held-out force error. One of:
    # auto, actual_frame, compliance. (changeable at run time)
    model: 'auto'
    # identify: ~/compute fits the links' mass and CoM with the sensors when the samples can
    # (unloaded plus the weight at two or more points); urdf: keep the URDF inertials. One of:
    # identify, urdf. (changeable at run time)
    link_inertia: 'identify'
    # one sigma of the prior on each link mass, relative to the URDF. (range 1e-06..1.0,
    # changeable at run time)
    mass_prior: 0.2
    # one sigma of the prior on each link CoM coordinate [m]. (range 1e-06..0.5, changeable at
    # run time)
    com_prior: 0.02
    # take a sample whenever the joints have been still for still_time. (changeable at run time)
    auto_capture: true
    # joints still this long make a still period [s]. (range 0.0..600.0, read only)
    still_time: 0.5
    # joints slower than this are still [rad/s]. (range 0.0..100.0, read only)
    still_velocity: 0.01
    # gauges are averaged over the last this many seconds of the still period [s]. (range
    # 0.001..600.0, read only)
    average_window: 0.3
    # ~/compute refuses with fewer samples. (range 12..1000000000, read only)
    min_samples: 12
    # where ~/record_excitation records a run of the arm moving (samples CSV with v: columns,
    # flushed every 0.5 s); empty = beside output_file (<output>.excitation.csv). (read only)
    excitation_file: ''
    # where ~/identify_dynamics writes output_file's calibration with the dynamics identified from
    # the run; empty = beside output_file (<output>.dynamics.yaml). (read only)
    dynamics_output_file: ''
    # ~/record_excitation stops by itself after this long [s]. (range 1.0..3600.0, read only)
    max_excitation_time: 300.0
    # ~/compute also writes a report PNG beside output_file (<output>.report.png: residuals,
    # crosstalk, predicted vs measured). (changeable at run time)
    write_report: true
