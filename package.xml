<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flutter_sim</name>
  <version>0.1.0</version>
  <description>Nonlinear aeroelastic simulation of a flexible all-moving control fin with root pitch
    freeplay (Lee and Kim, 1995), streamed on ROS 2 topics and recorded to MCAP.</description>
  <maintainer email="maintainers@flutter-sim.invalid">flutter_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- the launch files (launch/): not installable from PyPI here, needed by ros2 launch -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- rosdep's python3-numba is the distribution's numba, older than the numba >= 0.68.1 that
       setup.py requires (the compiled corner search needs it): after `rosdep install`, run
       `pip install "numba>=0.68.1"`. -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- No rosdep keys for these (none found in rosdistro's rosdep/python.yaml): install them
       with pip, as setup.py's install_requires lists them: panelaero==2025.8, mcap, zstandard
       and lz4 (MCAP chunk compression), dask[distributed], threadpoolctl, foxglove-sdk.
       pyNastran (Nastran decks, setup.py extras "nastran"): install it without its
       dependencies (pip's no-deps option) with cpylog, docopt-ng and colorama, as the Makefile
       does: its numpy < 2 pin would downgrade numpy, and it runs on numpy 2. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
