"""What every hexa process shares, whatever its job.

- :mod:`.realtime`: SCHED_FIFO for a deadline thread where permitted (else 1 ns timer slack)
- :mod:`.deadline`: ``run_at_rate``, the loop of every fixed-rate thread (absolute deadlines)
- :mod:`.gc_policy`: ``quiet_gc``, no automatic full collections in a real-time process
- :mod:`.ros_main`: ``run_node``, how every node's ``main()`` runs and stops its process
- :mod:`.dds`: ``use_loopback``, DDS sockets on the loopback interface only
- :mod:`.yaml_config`: reading and checking the YAML configuration files
- :mod:`.joint_state_cdr`: the 500 Hz JointStates as CDR bytes, both ways
- :mod:`.joints`: the drive names and their order on the ring
- :mod:`.compiled`: ``HEXA_REQUIRE_COMPILED``, a missing compiled extension as an error
"""

__version__ = "0.1.0"
