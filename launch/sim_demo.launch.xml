<?xml version="1.0"?>
<!-- The simulated arm, the calibrate node and (once a calibration exists) the estimator.
     1. ros2 launch torque_calib_ros sim_demo.launch.xml
        then, when the sim logs "routine calibration done":
        ros2 service call /calibrate/compute std_srvs/srv/Trigger
     2. ros2 launch torque_calib_ros sim_demo.launch.xml routine:=validation estimator:=true
        and compare /ee_wrench with /sim/true_wrench. -->
<launch>
  <arg name="calibration_file" default="sim_calibration.yaml" description="written by ~/compute, read by the estimator"/>
  <arg name="routine" default="calibration" description="what the simulated arm does: calibration, validation or idle"/>
  <arg name="estimator" default="false" description="also start the estimator (needs calibration_file)"/>
  <arg name="gauge_type" default="joint_state" description="gauge message type of all three nodes"/>
  <arg name="namespace" default="" description="namespace of the nodes and their topics"/>
  <arg name="estimator_params_file" default="$(find-pkg-share torque_calib_ros)/config/estimator.params.yaml" description="estimator parameter file"/>
  <arg name="calibrate_params_file" default="$(find-pkg-share torque_calib_ros)/config/calibrate.params.yaml" description="calibrate parameter file"/>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="torque_calib_ros" exec="sim" name="sim" output="screen">
      <param name="routine" value="$(var routine)"/>
      <param name="gauge_type" value="$(var gauge_type)"/>
    </node>
    <!-- The sim's base is mounted tilted 20 deg about x: this is its gravity (it logs it). -->
    <node pkg="torque_calib_ros" exec="calibrate" name="calibrate" output="screen">
      <param from="$(var calibrate_params_file)"/>
      <param name="sensors_file" value="$(find-pkg-share torque_calib_ros)/config/sensors.yaml"/>
      <param name="output_file" value="$(var calibration_file)"/>
      <param name="gravity" value="[0.0, -3.354072, -9.215237]"/>
      <param name="gauge_type" value="$(var gauge_type)"/>
    </node>
    <node pkg="torque_calib_ros" exec="estimator" name="estimator" output="screen" if="$(var estimator)">
      <param from="$(var estimator_params_file)"/>
      <param name="calibration_file" value="$(var calibration_file)"/>
      <param name="gauge_type" value="$(var gauge_type)"/>
    </node>
  </group>
</launch>
