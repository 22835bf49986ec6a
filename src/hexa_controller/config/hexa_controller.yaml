# ROS parameters of the hexa_controller nodes (installed to share/hexa_controller/config).
# Empty until the nodes exist; each node's parameters are added with it.
/**:
  ros__parameters: {}
