"""Input/output: the topic contract, CDR messages and MCAP bags (rosbag2-compatible)."""
