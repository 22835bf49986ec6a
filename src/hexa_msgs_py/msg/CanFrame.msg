# One raw CAN frame, for logging (fields close to can_msgs/Frame).

# stamp = bus/kernel timestamp of the frame; frame_id = the interface name (e.g. "can0").
std_msgs/Header header
# Arbitration ID: 11 bits for standard frames, 29 bits when is_extended.
uint32 id
# Remote transmission request frame (no data, dlc = requested length).
bool is_rtr
# Extended (29-bit) identifier.
bool is_extended
# Error frame (id carries the error class, data the details).
bool is_error
# Direction: true = received by the host, false = sent by the host.
bool is_rx
# CAN FD frame (data up to 64 bytes).
bool is_fd
# Data length code as on the bus (0..8 classic; 0..15 FD, which maps to 0..64 bytes).
uint8 dlc
# Payload: up to 8 bytes for classic CAN, up to 64 for CAN FD.
uint8[] data
