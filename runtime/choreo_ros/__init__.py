"""choreo_ros: the rospy shell around `choreo_runtime` (Python 3.8-compatible).

Everything that talks to ROS lives here; every decision is made by `choreo_runtime`. Modules:
`names` (every topic and frame, in one place), `messages` (the JSON carried on /sync, the
state broadcast and the operator topic), `pointcloud` (PointCloud2 ↔ numpy), `sound`,
`runlog`, and the nodes: `formation_member`, `network_test`, `obstacle_detection`,
`operator`, and the development-only `sim_bridge`.
"""
