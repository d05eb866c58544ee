"""pp_bag: rosbag2 (MCAP) sessions: the recorder and player nodes, the writer, recovery,
replay and the `pp bag` tools. Imports of pp only pp_common and pp_msgs."""
