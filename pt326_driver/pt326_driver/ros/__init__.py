"""The ROS plumbing every PT326 node shares: topics, parameters bound to a node, params files,
health on ``/diagnostics``, executors, the in-process graph, an orderly stop."""
