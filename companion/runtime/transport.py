"""Byte transports for MAVLink: udpin, udpout, tcp and serial, behind one small asyncio interface.

    udpin:HOST:PORT      listen (as beside mavlink-router or MAVProxy --out); replies go to the autopilot's
                         address, the source of the last datagram the codec decoded as the autopilot's
    udpout:HOST:PORT     send to HOST:PORT from an ephemeral port (the autopilot replies there)
    tcp:HOST:PORT        connect as a client; reconnects after the peer goes away
    serial:DEVICE:BAUD   a UART (e.g. serial:/dev/ttyAMA0:921600), read in a worker thread
"""

from __future__ import annotations

import asyncio
import ipaddress
import socket
from companion.link_url import Endpoint, parse_link_url

RECONNECT_S = 1.0
DAEMON_KINDS = ("udpin", "udpout", "tcp", "serial")


def parse_url(url: str) -> Endpoint:
    return parse_link_url(url, DAEMON_KINDS, listening=("udpin",))


def is_loopback_listener(endpoint: Endpoint) -> bool:
    """Whether only this machine can reach the port (a udpin bound to a loopback address)."""
    if endpoint.kind != "udpin":
        return True
    try:
        return ipaddress.ip_address(socket.gethostbyname(endpoint.host)).is_loopback
    except (OSError, ValueError):
        return False


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, queue: asyncio.Queue):
        self.queue = queue

    def datagram_received(self, data, addr):
        self.queue.put_nowait((data, addr))

    def error_received(self, exc):
        # An ICMP "port unreachable" while the autopilot is not up yet: keep going.
        pass


class Transport:
    """recv() waits for the next chunk of bytes and where it came from; send() never blocks (drops when there
    is no peer yet). On udpin nothing is sent until accept_peer() names the autopilot's address: a stray or
    hostile datagram on the port must not redirect the setpoint stream."""

    def __init__(self, endpoint: Endpoint):
        self.endpoint = endpoint
        self._queue: asyncio.Queue = asyncio.Queue()
        self._udp = None
        self._udp_proto: _UdpProtocol | None = None
        self._fixed_peer = None
        self._peer = None
        self._writer: asyncio.StreamWriter | None = None
        self._tcp_task: asyncio.Task | None = None
        self._serial = None
        self._serial_task = None
        self._closed = False

    async def open(self) -> "Transport":
        loop = asyncio.get_running_loop()
        e = self.endpoint
        if e.kind in ("udpin", "udpout"):
            self._udp_proto = _UdpProtocol(self._queue)
            if e.kind == "udpin":
                self._udp, _ = await loop.create_datagram_endpoint(lambda: self._udp_proto, local_addr=(e.host, e.port))
            else:
                self._fixed_peer = (socket.gethostbyname(e.host), e.port)
                self._udp, _ = await loop.create_datagram_endpoint(lambda: self._udp_proto, local_addr=("0.0.0.0", 0))
        elif e.kind == "tcp":
            self._tcp_task = asyncio.create_task(self._tcp_loop())
        else:
            import serial  # pyserial, a declared dependency; imported only for serial links

            self._serial = serial.Serial(e.host, e.port, timeout=0.1)
            self._serial_task = asyncio.create_task(self._serial_loop())
        return self

    async def _tcp_loop(self) -> None:
        e = self.endpoint
        while not self._closed:
            try:
                reader, self._writer = await asyncio.open_connection(e.host, e.port)
            except OSError:
                await asyncio.sleep(RECONNECT_S)
                continue
            try:
                while data := await reader.read(4096):
                    self._queue.put_nowait((data, None))
            except OSError:
                pass
            self._writer = None
            await asyncio.sleep(RECONNECT_S)

    async def _serial_loop(self) -> None:
        loop = asyncio.get_running_loop()
        while not self._closed:
            data = await loop.run_in_executor(None, self._serial.read, 4096)
            if data:
                self._queue.put_nowait((data, None))

    async def recv(self) -> tuple[bytes, object]:
        """(bytes, source address); the source is None on TCP and serial links, which have one peer."""
        return await self._queue.get()

    def accept_peer(self, source) -> None:
        """The bytes from `source` decoded as the autopilot's: send there from now on (udpin)."""
        if source is not None:
            self._peer = source

    def send(self, data: bytes) -> None:
        if not data:
            return
        if self._udp is not None:
            peer = self._fixed_peer or self._peer
            if peer is not None:
                self._udp.sendto(data, peer)
        elif self._writer is not None:
            self._writer.write(data)
        elif self._serial is not None:
            self._serial.write(data)

    async def close(self) -> None:
        self._closed = True
        if self._udp is not None:
            self._udp.close()
        if self._tcp_task is not None:
            self._tcp_task.cancel()
        if self._writer is not None:
            self._writer.close()
        if self._serial_task is not None:
            self._serial_task.cancel()
        if self._serial is not None:
            self._serial.close()


async def open_transport(url: str) -> Transport:
    return await Transport(parse_url(url)).open()
