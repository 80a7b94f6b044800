<?xml version="1.0"?>
<!--
  The gear_dyn_ros simulation node on a ROS 2 machine:

    ros2 launch gear_dyn_ros gear_dyn.launch.xml
    ros2 launch gear_dyn_ros gear_dyn.launch.xml scenario:=crack_growth.yaml \
        namespace:=rig1 node_name:=gd2 record_path:=/tmp/runs/ record_topics:=compact

  Every argument maps onto one parameter of the node (docs/parameters.md) or onto the node's
  name, namespace or parameter file.  The node loads the installed config/gear_params.yaml
  itself first; params_file is loaded after it and the arguments below after that.
-->
<launch>
  <arg name="params_file" default="$(find-pkg-share gear_dyn_ros)/config/gear_params.yaml"
       description="ROS parameter file loaded after the installed config/gear_params.yaml"/>
  <arg name="scenario" default=""
       description="scenario YAML (a path or a shipped name such as run_up.yaml); '' = none"/>
  <arg name="record_path" default=""
       description="MCAP recording: '' = off, a folder (ending in /) or a .mcap file"/>
  <arg name="record_topics" default="all"
       description="presets all, compact, lossless and/or topic keys, comma-separated"/>
  <arg name="foxglove_port" default="0"
       description="TCP port of the Foxglove WebSocket server; 0 = off"/>
  <arg name="namespace" default="" description="namespace of the node"/>
  <arg name="node_name" default="gear_dyn" description="name of the node"/>
  <arg name="use_sim_time" default="false"
       description="the node's ROS clock follows /clock (the simulation time it publishes)"/>

  <node pkg="gear_dyn_ros" exec="sim" name="$(var node_name)" namespace="$(var namespace)"
        output="screen">
    <param from="$(var params_file)"/>
    <param name="scenario" value="$(var scenario)" type="str"/>
    <param name="record_path" value="$(var record_path)" type="str"/>
    <param name="record_topics" value="$(var record_topics)" type="str"/>
    <param name="foxglove_port" value="$(var foxglove_port)" type="int"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
  </node>
</launch>
