"""ROS 2 (Jazzy) nodes: simulator, leader_controller, analyzer, recorder, and the ``demo``
sub-command that runs them as separate processes. See the README ("ROS 2 nodes") for topics, services
and parameters. Importing this package imports no rclpy (the CLI loads ``nodes.demo``)."""
