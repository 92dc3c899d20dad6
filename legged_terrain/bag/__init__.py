"""rosbag2 bags (MCAP, sqlite3) read and written through rosbags and mcap."""
