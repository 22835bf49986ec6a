# ROS parameters of the hexa_hil_bridge nodes (installed to share/hexa_hil_bridge/config).
# Empty until the nodes exist; each node's parameters are added with it.
/**:
  ros__parameters: {}
