"""ROS-native recordings of a game: rosbag2-compatible MCAP bags, their recorder, player and recovery."""
