"""ROS 2 (Jazzy) nodes: simulator, leader_controller, analyzer, recorder, and the ``demo``
sub-command that runs them as separate processes. See docs/ros-interface.md for topics, services
and parameters (the topic table itself is :mod:`.interface`). Importing this package imports no rclpy (the CLI loads ``nodes.demo``)."""
