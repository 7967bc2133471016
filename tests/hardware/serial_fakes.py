"""What the device modules' tests put behind a serial port, and run them with.

:class:`FakePort` is a device behind a module's opener on virtual time, and
:class:`FakeTransport` what its opener hands the module;
:class:`PtyDevice` is a device on a real pseudo-terminal on the wall clock,
served by a thread, that can be plugged and unplugged like a USB cable;
:class:`DeviceRun` runs one device module on the wall clock.
"""

from __future__ import annotations

import asyncio
import errno
import os
import threading
import tty
from collections.abc import Callable
from pathlib import Path
from typing import Any

from robomagellan.hardware.emulator import first_on_the_cpu
from robomagellan.executive import topics
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Diagnostic
from robomagellan.runtime.module import Module


class FakeTransport:
    """The asyncio transport of a fake port: ``on_write`` gets what the module writes, until it is closed."""

    def __init__(self, on_write: Callable[[bytes], None] | None = None) -> None:
        self.closed = False
        self._on_write = on_write

    def write(self, data: bytes) -> None:
        if not self.closed and self._on_write is not None:
            self._on_write(data)

    def close(self) -> None:
        self.closed = True

    def is_closing(self) -> bool:
        return self.closed

    def get_write_buffer_size(self) -> int:
        return 0


class FakePort:
    """A device behind a module's opener, on virtual time: its port opens while ``present``.

    Subclasses take what the module writes in :meth:`written` and talk back
    with :meth:`send`; :meth:`unplug` pulls the cable (the module sees EIO).
    """

    def __init__(self) -> None:
        self.present = True
        #: when each open was tried (loop time), and at what baud rate
        self.open_attempts: list[float] = []
        self.open_bauds: list[int] = []
        self.protocol: asyncio.Protocol | None = None
        self.transport: FakeTransport | None = None

    async def open(self, port: str, baudrate: int, protocol: asyncio.Protocol) -> FakeTransport:
        """The module's opener."""
        self.open_attempts.append(asyncio.get_running_loop().time())
        self.open_bauds.append(baudrate)
        if not self.present:
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", port)
        self.opened()
        self.protocol, self.transport = protocol, FakeTransport(self.written)
        return self.transport

    def opened(self) -> None:
        """A new connection begins (a device that keeps per-connection state starts it again here)."""

    def written(self, data: bytes) -> None:
        """What the module wrote."""

    def send(self, data: bytes) -> None:
        """Bytes from the device to the module, now (nothing while the port is closed)."""
        if self.transport is not None and not self.transport.closed and self.protocol is not None:
            self.protocol.data_received(data)

    def unplug(self) -> None:
        self.present = False
        if self.transport is not None and self.protocol is not None and not self.transport.closed:
            self.transport.closed = True
            self.protocol.connection_lost(OSError(errno.EIO, "Input/output error"))


class PtyDevice:
    """A device on a pseudo-terminal: a thread runs :meth:`serve` while the test's device is plugged.

    ``link`` is the device's stable name (a symlink to the pty's slave, as a
    udev rule names a USB adapter, or ``/dev/serial0`` the Pi's UART).
    ``plug()`` makes a new pty and points the link at it; ``unplug()``
    removes the link and closes the pty, as pulling the cable does. The
    slave is held open in raw mode, so that nothing is echoed or translated
    before the module opens it. Subclasses write :meth:`serve`, which the
    thread calls again and again until the device is closed: it uses
    :attr:`master` (None while unplugged) under :attr:`lock`, and returns
    within a few milliseconds.
    """

    name = "pty-device"

    def __init__(self, link: Path, *, nonblocking: bool = False) -> None:
        self.link = link
        self.lock = threading.Lock()
        self._nonblocking = nonblocking
        self._fds: tuple[int, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)

    def start(self) -> None:
        """Start serving (subclasses call this at the end of their ``__init__``)."""
        self._thread.start()

    @property
    def master(self) -> int | None:
        """The pty's master descriptor, None while unplugged (read it under :attr:`lock`)."""
        return None if self._fds is None else self._fds[0]

    def plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        if self._nonblocking:
            os.set_blocking(master, False)
        with self.lock:
            self._fds = (master, slave)
        os.symlink(os.ttyname(slave), self.link)

    def unplug(self) -> None:
        self.link.unlink(missing_ok=True)
        with self.lock:
            fds, self._fds = self._fds, None
        if fds is not None:
            for fd in fds:
                os.close(fd)

    def stopped(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s; True once the device is closed."""
        return self._stop.wait(timeout)

    def _run(self) -> None:
        first_on_the_cpu()  # a device of its own (Linux: a thread's nice value is its own)
        while not self._stop.is_set():
            self.serve()

    def serve(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.unplug()


class DeviceRun:
    """A wall-clock runtime with one device module on ``port``: what it published on ``topic``, its diagnostics."""

    def __init__(self, module: type[Module], topic: str, message: type, port: Path, **params: Any) -> None:
        self.runtime = Runtime(simulated=False)
        self.module = self.runtime.add_module(module, port=str(port), **params)
        self.published: list[Any] = []
        self.diagnostics: list[Diagnostic] = []
        self.runtime.bus.listen(topic, message, self.published.append)
        self.runtime.bus.listen(topics.DIAGNOSTICS, Diagnostic,
                                lambda d: self.diagnostics.append(d) if d.name == module.name else None)

    def messages(self) -> list[str]:
        return [d.message for d in self.diagnostics]

    async def until(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        clock = self.runtime.clock
        deadline = clock.now() + timeout
        while not condition():
            assert clock.now() < deadline, f"timed out after {timeout} s waiting for {what}"
            await clock.sleep(0.02)
