<?xml version="1.0"?>
<!-- The calibrate node on a real arm: hang the weight, move through static poses, then
     ros2 service call /calibrate/compute std_srvs/srv/Trigger
     ros2 launch torque_calib_ros calibrate.launch.xml sensors_file:=my_sensors.yaml \
         output_file:=my_arm.yaml gauges_topic:=/my_driver/torque_raw -->
<launch>
  <arg name="sensors_file" description="sensor layout YAML (required)"/>
  <arg name="output_file" default="calibration.yaml" description="where ~/compute writes the calibration"/>
  <arg name="gravity" default="[0.0, 0.0, -9.80665]" description="gravity in base coordinates [m/s^2]"/>
  <arg name="urdf_file" default="" description="URDF of the robot; empty: take it from the robot_description topic"/>
  <arg name="robot_description_topic" default="robot_description" description="topic serving the URDF (transient local, as robot_state_publisher)"/>
  <arg name="gauges_topic" default="gauges" description="the raw gauge readings"/>
  <arg name="joint_states_topic" default="joint_states" description="sensor_msgs/JointState of the arm"/>
  <arg name="gauge_type" default="array" description="array (Float64MultiArray in the sensor order) or joint_state"/>
  <arg name="namespace" default="" description="namespace of the node and its topics"/>
  <arg name="params_file" default="$(find-pkg-share torque_calib_ros)/config/calibrate.params.yaml" description="parameter file (ROS format); the arguments above override it"/>

  <node pkg="torque_calib_ros" exec="calibrate" name="calibrate" namespace="$(var namespace)" output="screen" if="$(eval &quot;'$(var urdf_file)' != ''&quot;)">
    <param from="$(var params_file)"/>
    <param name="sensors_file" value="$(var sensors_file)"/>
    <param name="output_file" value="$(var output_file)"/>
    <param name="gravity" value="$(var gravity)"/>
    <param name="urdf_file" value="$(var urdf_file)"/>
    <param name="gauge_type" value="$(var gauge_type)"/>
    <remap from="gauges" to="$(var gauges_topic)"/>
    <remap from="joint_states" to="$(var joint_states_topic)"/>
  </node>
  <node pkg="torque_calib_ros" exec="calibrate" name="calibrate" namespace="$(var namespace)" output="screen" unless="$(eval &quot;'$(var urdf_file)' != ''&quot;)">
    <param from="$(var params_file)"/>
    <param name="sensors_file" value="$(var sensors_file)"/>
    <param name="output_file" value="$(var output_file)"/>
    <param name="gravity" value="$(var gravity)"/>
    <param name="gauge_type" value="$(var gauge_type)"/>
    <remap from="gauges" to="$(var gauges_topic)"/>
    <remap from="joint_states" to="$(var joint_states_topic)"/>
    <remap from="robot_description" to="$(var robot_description_topic)"/>
  </node>
</launch>
