"""rosbag2 bags of a bench run: written durably, read back, repaired; the ``record`` command
and its recorder node."""
