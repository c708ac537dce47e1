cmake_minimum_required(VERSION 3.0.2)
project(choreo_runtime)

# Pure Python: no messages, no compiled code. The Python packages (choreo_runtime, choreo_ros)
# are declared in setup.py.
find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

catkin_install_python(
  PROGRAMS
    nodes/formation_member
    nodes/network_test
    nodes/obstacle_detection
    nodes/operator
    nodes/sim_bridge
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)

install(DIRECTORY launch DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
