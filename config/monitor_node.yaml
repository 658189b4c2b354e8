# Parameters of monitor_node (delta_balance/nodes/monitor_node.py), which records every topic
# of the suite to a bag and publishes the shaking metrics of each move:
#   monitor_node --ros-args --params-file config/monitor_node.yaml -p bag_path:=my_bag
# All are read once at start.  The bag is closed, readable, when the node stops (SIGINT,
# SIGTERM); `delta-balance analyze BAG` recomputes the metrics from it.
/**/monitor_node:
  ros__parameters:
    robot_config: ''        # robot description YAML; '' = the built-in paper_delta.yaml
    bag_path: ''            # '' = delta_bag_<date>_<time> in the working directory; an
                            # existing path is never overwritten (a numbered one is taken)
    storage: mcap           # mcap or sqlite3
    record: true            # false: metrics only, no bag
