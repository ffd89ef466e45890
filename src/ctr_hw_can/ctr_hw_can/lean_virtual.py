"""python-can's virtual bus without its per-frame ``deepcopy``.

``can.interfaces.virtual.VirtualBus.send`` deep-copies every frame once per receiver
(26 us a frame here, `python -m timeit`), and the simulated stack moves about 4,000 frames a
second between the driver and its simulated drives at 250 Hz (11 a cycle, each delivered to
the other side and echoed to the driver). :class:`LeanVirtualBus` delivers the same frames
(every field, a payload of its own per receiver, the send time as timestamp, ``channel``
and ``is_rx`` set as python-can sets them) built by ``can.Message`` instead (2 us).

It is a ``VirtualBus`` on python-can's own channel table, so a ``LeanVirtualBus`` and a
plain ``can.Bus(interface='virtual')`` on one channel see each other's frames (a canopen
client in a test keeps working). Like python-can's, it models no bit timing, arbitration or
bus load.
"""
from __future__ import annotations

import queue
import time

import can
from can.interfaces.virtual import VirtualBus

__all__ = ['LeanVirtualBus']


class LeanVirtualBus(VirtualBus):
    """A python-can virtual bus whose ``send`` copies a frame by its fields."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Deliver ``msg`` to every other bus on the channel (and to this one if it echoes)."""
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            copy = can.Message(
                timestamp=timestamp, arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame, channel=self.channel_id, dlc=msg.dlc,
                data=bytearray(msg.data), is_fd=msg.is_fd, is_rx=bus_queue is not self.queue,
                bitrate_switch=msg.bitrate_switch,
                error_state_indicator=msg.error_state_indicator, check=False)
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError('Could not send message to one or more recipients')
