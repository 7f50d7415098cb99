"""The serial port under dynamixel-sdk, with three of the SDK's traps fixed at the source.

``dynamixel_sdk.PortHandler`` is subclassed, not replaced, so every packet is
still framed, stuffed and checked by the SDK. What changes:

* **Exclusive lock.** ``openPort`` takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on the
  device, so a second fetchd (or a stray terminal program) cannot interleave
  bytes with ours; a port already locked is a clear DriverError.
* **No busy-polling.** The SDK reads with ``timeout=0`` in a tight loop until a
  reply or its timeout (81 % of a core measured). :meth:`readPort` instead waits
  in ``select`` until bytes arrive or the packet's time is up, which frees the
  CPU and, in the harness, the GIL for the emulator thread.
* **Monotonic timeouts and a configurable reply budget.** The SDK times packets
  on ``time.time()`` (a wall-clock step breaks them) and allows a fixed 34 ms
  (two 16 ms USB latency timers + 2 ms) beyond the bytes' transfer time;
  here it is ``time.monotonic()`` and ``reply_timeout`` from config.
"""

from __future__ import annotations

import fcntl
import select
import time

from dynamixel_sdk import PortHandler

from ...errors import DriverError

#: errors a pulled cable or a vanished pty raise from pyserial, os and termios
try:
    import termios
    from serial import SerialException
    PORT_ERRORS: tuple[type[BaseException], ...] = (SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover - pyserial is a dependency of dynamixel-sdk
    PORT_ERRORS = (OSError,)


class LockedPort(PortHandler):
    """A PortHandler that locks its device, waits instead of spinning, and times on the monotonic clock."""

    def __init__(self, port_name: str, reply_timeout: float) -> None:
        super().__init__(port_name)
        self.reply_timeout_ms = reply_timeout * 1000.0

    def open(self, baudrate: int) -> None:
        """Open, lock and set ``baudrate``; DriverError naming the port and the cause on failure."""
        try:
            ok = self.setBaudRate(baudrate)
        except PORT_ERRORS as exc:
            raise DriverError(f"dynamixel: cannot open serial port {self.port_name}: {exc}") from exc
        if not ok:
            raise DriverError(f"dynamixel: baud rate {baudrate} is not one the SDK supports "
                              f"(9600 ... 4500000 in its fixed steps)")
        try:
            fcntl.flock(self.ser.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            self.ser.close()
            self.is_open = False
            raise DriverError(f"dynamixel: serial port {self.port_name} is in use by another process "
                              f"(exclusive lock refused: {exc.strerror})") from exc

    def close(self) -> None:
        """Release the lock and the device; never raises."""
        if self.ser is None:
            return
        try:
            fcntl.flock(self.ser.fileno(), fcntl.LOCK_UN)
        except (OSError, ValueError):
            pass
        try:
            self.ser.close()
        except PORT_ERRORS:
            pass
        self.is_open = False

    # -- SDK hooks -----------------------------------------------------------------------------

    def readPort(self, length):
        if self.ser.in_waiting == 0:
            remaining = (self.packet_timeout - self.getTimeSinceStart()) / 1000.0
            if remaining > 0:
                select.select([self.ser.fileno()], [], [], remaining)
        return self.ser.read(length)

    def setPacketTimeout(self, packet_length):
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + self.reply_timeout_ms

    def getCurrentTime(self):
        return time.monotonic() * 1000.0
