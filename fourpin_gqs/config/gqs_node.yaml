# gqs_node's ROS parameters, their defaults (installed to share/fourpin_gqs/config/).
# Override with `-p name:=value` or `--params-file`.
/**:
  ros__parameters:
    cache_size: 64            # objects whose scorer and plan stay in memory (LRU)
