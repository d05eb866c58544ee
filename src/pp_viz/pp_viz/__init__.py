"""pp_viz: the visualization node (visualization_msgs/MarkerArray for RViz and Foxglove) and
its markers."""
