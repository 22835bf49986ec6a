"""python-can's ``virtual`` bus without its per-recipient ``deepcopy`` (ROS-free).

:class:`can.interfaces.virtual.VirtualBus` deep-copies every frame for every recipient, which is
about 20 µs a frame here: with the bridge and the simulated target in one process (the
all-in-one runner, the demo) that is some 8 % of a core at the protocol's 4,000 frames/s.
:class:`FastVirtualBus` builds each recipient's copy as a new :class:`can.Message` instead, with
the same fields, its own data buffer and the same timestamp, channel and ``is_rx`` rules. It
joins the same channels as ``virtual`` buses (both kinds can share a channel).

:func:`register` makes it available as ``can.Bus(interface="hexa_virtual", channel=...)``.
"""

from __future__ import annotations

import queue
import time

import can
from can.interfaces.virtual import VirtualBus

from .backends import register_backend

INTERFACE = "hexa_virtual"


class FastVirtualBus(VirtualBus):
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        data = bytes(msg.data)
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            copy = can.Message(
                timestamp=timestamp,
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame,
                channel=self.channel_id,
                dlc=msg.dlc,
                data=data,
                is_fd=msg.is_fd,
                is_rx=bus_queue is not self.queue,
                bitrate_switch=msg.bitrate_switch,
                error_state_indicator=msg.error_state_indicator,
            )
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")


def register() -> None:
    """Make ``interface="hexa_virtual"`` known to :func:`can.Bus` in this process."""
    register_backend(INTERFACE, __name__, "FastVirtualBus")
