"""Sabertooth (Dimension Engineering) packetized serial: the bytes the Arduino sends, and the voltage.

Packet: [address 128..135][command 0..127][data 0..127][(address + command + data) & 0x7F]
(Sabertooth 2x12 user guide pp. 17-19). Drive commands: 0/1 motor 1 forward/back, 4/5 motor 2
forward/back, data = speed 0..127. The DE Arduino library's ``Sabertooth::motor(m, power)``
clamps power to +-126 and sends command ``(m == 2 ? 4 : 0) + (power < 0)`` with data ``|power|``.

Voltage: the driver's PWM is ~32 kHz, far above the motor's electrical corner (~300 Hz), so the
motor sees the average, ``supply_v * data / 127``; the drive is synchronous-regenerative, so this
holds in all four quadrants. Driver losses, ramping and the driver's own serial timeout are not
modelled.
"""
from __future__ import annotations

from typing import Literal

from numba import njit
from pydantic import Field

from ..config import Params
from ..errors import ScrewSimError

FULL_SCALE = 127  # data byte of full speed
LIBRARY_LIMIT = 126  # DE library clamp on motor(power)
_DRIVE_COMMANDS = {0: (1, 1), 1: (1, -1), 4: (2, 1), 5: (2, -1)}  # command -> (motor, sign)


class PacketError(ScrewSimError, ValueError):
    """A Sabertooth packet is malformed or its checksum is wrong."""


class SabertoothParams(Params):
    """One Sabertooth channel driving one screw motor."""

    supply_v: float = Field(12.0, ge=6.0, le=24.0)  # 2x12 input range (6-24 V nominal)
    address: int = Field(128, ge=128, le=135)  # DIP-switch address, 128 by default
    motor: Literal[1, 2] = 1
    # Resistance between the supply and the driver (bench-supply leads, the tether's wires,
    # connectors) [ohm]: the bus sags by R I_bus under load. 0 = a stiff supply.
    source_resistance_ohm: float = Field(0.0, ge=0.0, le=20.0)
    # Current limit of the channel [A]: the driver lowers the voltage so the motor current stays
    # under it. None = no limit below what the motor can draw (the 2x12's own limit, 12 A,
    # is above the gearmotor's 5.5 A stall current).
    current_limit_a: float | None = Field(None, gt=0.0, le=100.0)


@njit(cache=True)
def clamp_power(power):
    """Clamp a signed power to the DE library's +-126: the power ``motor_packet`` sends, as
    ``parse_packet`` and ``signed_power`` read it back (tested over the whole range)."""
    return max(-LIBRARY_LIMIT, min(LIBRARY_LIMIT, power))


def packet(address: int, command: int, data: int) -> bytes:
    """Four-byte packet with its 7-bit checksum."""
    if not 128 <= address <= 135:
        raise PacketError(f"address: must be in [128, 135] (got {address})")
    if not (0 <= command <= 127 and 0 <= data <= 127):
        raise PacketError(f"command and data: must be in [0, 127] (got {command}, {data})")
    return bytes([address, command, data, (address + command + data) & 0x7F])


def motor_packet(address: int, motor: int, power: int) -> bytes:
    """Packet for ``Sabertooth::motor(motor, power)``, power in [-127, 127] clamped to +-126."""
    power = clamp_power(int(power))
    command = (4 if motor == 2 else 0) + (1 if power < 0 else 0)
    return packet(address, command, abs(power))


def parse_packet(buf: bytes) -> tuple[int, int, int]:
    """(address, command, data) of a packet; PacketError on bad framing or checksum."""
    if len(buf) != 4:
        raise PacketError(f"packet: must be 4 bytes (got {len(buf)})")
    address, command, data, checksum = buf
    if not 128 <= address <= 135 or command > 127 or data > 127:
        raise PacketError(f"packet: bad framing {bytes(buf).hex()}")
    if (address + command + data) & 0x7F != checksum:
        raise PacketError(f"packet: checksum {checksum} != {(address + command + data) & 0x7F}")
    return address, command, data


def signed_power(command: int, data: int) -> tuple[int, int]:
    """(motor, signed power) of a drive command."""
    if command not in _DRIVE_COMMANDS:
        raise PacketError(f"command: {command} is not a motor drive command (0, 1, 4, 5)")
    motor, sign = _DRIVE_COMMANDS[command]
    return motor, sign * data


@njit(cache=True)
def power_to_voltage(power, supply_v):
    """Average motor voltage of a signed power (linear PWM): quantized in steps of supply/127."""
    return supply_v * power / FULL_SCALE


@njit(cache=True)
def duty(power):
    """PWM duty cycle of a signed power, in [0, 1]."""
    return abs(power) / FULL_SCALE
