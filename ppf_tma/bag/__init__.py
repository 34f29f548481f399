"""Rosbag tools: the only code that imports rosbags."""
