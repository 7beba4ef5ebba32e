<?xml version="1.0"?>
<!-- One fin, the twin of sim_node.launch.py:
     ros2 launch flutter_sim sim_node.launch.xml airspeed:=140.0 namespace:=fin1 -->
<launch>
  <arg name="namespace" default="" description="namespace of the node and its relative topics (e.g. fin1)"/>
  <arg name="params_file" default="$(find-pkg-share flutter_sim)/config/sim_node.yaml" description="parameters file (ros__parameters) loaded first"/>
  <arg name="airspeed" default="130.0" description="free-stream airspeed U [m/s]"/>
  <arg name="record" default="true" description="record every topic to a rosbag2/MCAP bag"/>
  <arg name="record_dir" default="runs" description="directory that receives one bag per run"/>
  <arg name="use_sim_time" default="false" description="follow an external /clock in lockstep (co-simulation)"/>
  <arg name="publish_clock" default="false" description="be the clock source: publish sim time on /clock"/>
  <arg name="dds_profile" default="$(find-pkg-share flutter_sim)/config/fastdds_localhost.xml" description="Fast DDS XML profile of the node (default: localhost only)"/>
  <!-- an unknown argument (airspeeed:=140) is warned about, naming the nearest declared one -->
  <include file="$(find-pkg-share flutter_sim)/launch/check_arguments.launch.py">
    <arg name="declared" value="namespace,params_file,airspeed,record,record_dir,use_sim_time,publish_clock,dds_profile"/>
  </include>
  <set_env name="FASTRTPS_DEFAULT_PROFILES_FILE" value="$(var dds_profile)"/>
  <set_env name="FASTDDS_DEFAULT_PROFILES_FILE" value="$(var dds_profile)"/>
  <node pkg="flutter_sim" exec="sim_node" name="sim_node" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="airspeed" value="$(var airspeed)" type="float"/>
    <param name="record" value="$(var record)" type="bool"/>
    <param name="record_dir" value="$(var record_dir)" type="str"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="publish_clock" value="$(var publish_clock)" type="bool"/>
  </node>
</launch>
