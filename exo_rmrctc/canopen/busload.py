"""A CAN bus's load from its PDO mapping, its bit rate and the cycle's rate, worst case.

Classic CAN, base frame format (11-bit identifiers), with the worst-case bit stuffing and
the 3-bit interframe space: a frame of s data bytes takes
    47 + 8 s + floor((33 + 8 s) / 4) bits
(Davis, Burns, Bril and Lukkien, "Controller Area Network (CAN) schedulability analysis:
refuted, revisited and revised", Real-Time Systems 35, 2007, eq. 1 with g = 34): 55 bits for
a SYNC, 95 for 4 bytes, 135 for 8.

CAN FD (ISO 11898-1:2015), base format with the bit rate switch: the arbitration phase and
the end of frame at the nominal rate (SOF to BRS, 17 bits, and up to 4 stuff bits; CRC
delimiter, ACK, EOF and interframe space, 13 bits), the rest at the data rate (ESI, DLC and
the data with up to one stuff bit in four; the stuff count, 4 bits; the CRC, 17 bits up to
16 data bytes, 21 above; its fixed stuff bits, one in four). Data sizes round up to the DLC's
(0-8, 12, 16, 20, 24, 32, 48, 64 bytes).

One cycle is the SYNC and every drive's PDOs; the heartbeats (each drive's, and the
master's where the drives watch it) come on top at their own periods.
"""
from dataclasses import dataclass
import math

__all__ = ['classic_frame_bits', 'fd_frame_s', 'frame_s', 'BusLoad', 'bus_load', 'FD_SIZES']

FD_SIZES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def classic_frame_bits(size):
    """Worst-case bits on the wire of a classic base-format frame of `size` data bytes."""
    if not 0 <= size <= 8:
        raise ValueError(f'size must be 0 to 8 bytes on classic CAN (size: {size})')
    return 47 + 8 * size + (33 + 8 * size) // 4


def fd_frame_s(size, nominal_bps, data_bps):
    """Worst-case seconds of a CAN FD base-format frame (bit rate switched) of `size` bytes."""
    padded = next((s for s in FD_SIZES if s >= size), None)
    if padded is None:
        raise ValueError(f'size must be 0 to 64 bytes on CAN FD (size: {size})')
    nominal_bits = 17 + 4 + 13
    crc = 17 if padded <= 16 else 21
    data_bits = (5 + 8 * padded + (4 + 8 * padded) // 4 + 4 + crc
                 + math.ceil((4 + crc) / 4))
    return nominal_bits / nominal_bps + data_bits / data_bps


def frame_s(size, bitrate, data_bitrate=0):
    """Seconds of one frame: classic at bitrate, or CAN FD with data_bitrate > 0."""
    if data_bitrate:
        return fd_frame_s(size, bitrate, data_bitrate)
    return classic_frame_bits(size) / bitrate


@dataclass(frozen=True)
class BusLoad:
    """One bus's load. frames: ((what, data bytes, frames per cycle), ...) of one cycle;
    cycle_s: their time on the wire (s); background: the heartbeats' share of the bus."""

    name: str
    bitrate: float
    data_bitrate: float
    rate_hz: float
    drives: int
    frames: tuple
    cycle_s: float
    background: float

    @property
    def load(self):
        """The fraction of the bus's time taken, worst case."""
        return self.cycle_s * self.rate_hz + self.background

    def max_rate_hz(self, limit):
        """The highest cycle rate that keeps the load at or under limit (0 when the
        heartbeats alone exceed it)."""
        return max(0.0, (limit - self.background) / self.cycle_s)

    def describe(self):
        kind = (f'CAN FD {self.bitrate / 1e6:g}/{self.data_bitrate / 1e6:g} Mbit/s'
                if self.data_bitrate else f'classic CAN {self.bitrate / 1e6:g} Mbit/s')
        frames = ' + '.join(f'{n} x {what} ({size} B)' for what, size, n in self.frames)
        return (f'bus {self.name}: {self.drives} drives at {self.rate_hz:g} Hz on {kind}: '
                f'{100 * self.load:.1f} % worst case ({frames}: {1e6 * self.cycle_s:.0f} us '
                f'a cycle; heartbeats {100 * self.background:.2f} %)')

    def check(self, limit):
        """ValueError when the load is over limit, with the rate that would fit."""
        if self.load > limit:
            raise ValueError(
                f'bus {self.name}: load must be <= {100 * limit:g} % (load: '
                f'{100 * self.load:.1f} %: {self.describe()}); at most '
                f'{self.max_rate_hz(limit):.0f} Hz fits, or split the drives over more buses')

    def diagnostics(self):
        return {f'bus_{self.name}_load_pct': round(100 * self.load, 1),
                f'bus_{self.name}_cycle_us': round(1e6 * self.cycle_s, 1),
                f'bus_{self.name}_max_rate_hz': round(self.max_rate_hz(1.0), 1)}


def bus_load(name, bitrate, rate_hz, drives, pdos, heartbeat_s, master_heartbeat_s=0.0,
             data_bitrate=0):
    """The BusLoad of `drives` drives each with the PDOs pdos ((label, bytes), ...) every
    cycle at rate_hz after one SYNC; each drive's heartbeat every heartbeat_s s and the
    master's every master_heartbeat_s s (0: none)."""
    if not (rate_hz > 0 and bitrate > 0):
        raise ValueError(f'rate_hz and bitrate must be > 0 (rate_hz: {rate_hz}, bitrate: '
                         f'{bitrate})')
    frames = [('SYNC', 0, 1)] + [(label, size, drives) for label, size in pdos]
    cycle = sum(n * frame_s(size, bitrate, data_bitrate) for _what, size, n in frames)
    beat = frame_s(1, bitrate, data_bitrate)
    background = (drives * beat / heartbeat_s if heartbeat_s > 0 else 0.0) + (
        beat / master_heartbeat_s if master_heartbeat_s > 0 else 0.0)
    return BusLoad(name, float(bitrate), float(data_bitrate), float(rate_hz), int(drives),
                   tuple(frames), cycle, background)
