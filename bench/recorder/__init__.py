"""Recorder benchmark: ``python -m bench.recorder`` (a command, not a test).

Three parts (``--parts writer,dds,suite``; all by default):

``writer``
    :class:`~hexa_recording.mcap_writer.McapBagWriter` throughput in messages/s for realistic
    serialized messages: JointState with 6 axes, CanFrame, PoseStamped, DiagnosticArray (a
    bridge-sized status), and the suite's mix (per second: 4,100 CanFrames, 1,500 JointStates, 500
    PoseStamped, 4 DiagnosticArrays). The messages follow a smooth trajectory and no 1 MiB
    chunk holds the same message twice, so zstd sees realistic data. References in the same
    process and with the same loop: the bare ``mcap`` Writer with the same chunk size and
    compression, and writing the raw bytes to a file. Goal (issue 6): >= 100k msgs/s with zstd.
``dds``
    End-to-end: the real recorder process (``python -m hexa_recording.recorder_node``) records
    one topic that a publisher process fills with pre-serialized JointStates at a fixed rate
    (reliable, depth 1000, as fast as it can at rate 0). Reports the messages published, the
    messages in the bag (received = written), the loss, and the CPU of both processes while
    publishing. Reference at the maximum rate: a bare subscriber with the recorder's subscription
    QoS on rclpy's EventsExecutor that only counts (what rclpy's fastest executor can take).
``suite``
    The extra CPU the recorder costs the running suite: bridge + target_sim
    (``test/helpers/bridge_with_sim.py``), ``controller`` and ``ik_service`` run for
    ``--suite-seconds``, first alone, then with the recorder recording every topic, then with the
    recorder and the bridge's own CAN recording (``record:=true``). The controller is enabled
    (``/hexa/controller/enable``, which enables the target) and holds the home pose, so the
    bridge sends its command frames (``--no-enable``: leave it disabled). For 2 shared cores the
    supervision is relaxed: the bridge's ``silent_cycles`` 50, the controller's
    ``feedback_max_age`` 50 ms for 25 cycles (a scheduling hiccup must not end a run in a fault;
    the data rates are the same). The CPU of each process comes from ``/proc/<pid>/stat``
    (utime + stime) over the window, in % of one core. The machine's other load over the window
    (the CPU time of every other live process, from its ``/proc/<pid>/stat``: a lower bound) is
    reported too.

Every figure is repeated (``--repeats``) and reported as median [min-max], since the machine is
shared. ``--json FILE`` writes everything. The command exits 1 when the writer misses its goal
(on its best repeat, for JointState, CanFrame and the suite mix).
DDS stays on this machine: the loopback profile (``hexa_runtime.dds``) and ``--domain-id``
(default 42).
"""
