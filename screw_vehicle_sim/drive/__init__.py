"""Drive chain of one screw: firmware PID, Sabertooth command, DC gearmotor, encoder."""
from .chain import (DriveParams, DriveSample, DriveState, JointState, bench_joint, check_rpm,
                    command_rpm, new_state, run_on_joint, step)
from .encoder import EncoderState, ticks_to_rad
from .firmware import FirmwareParams, PidState, host_ticks_per_frame, pwm_to_power
from .motor import (GearmotorParams, MotorConstants, motor_constants, motor_torque_nm,
                    reflected_inertia_kg_m2)
from .sabertooth import (PacketError, SabertoothParams, clamp_power, motor_packet, packet, parse_packet,
                         power_to_voltage, signed_power)

__all__ = [
    "DriveParams", "DriveSample", "DriveState", "JointState", "bench_joint", "check_rpm", "command_rpm",
    "new_state", "run_on_joint", "step", "EncoderState", "ticks_to_rad", "FirmwareParams", "PidState",
    "host_ticks_per_frame", "pwm_to_power", "GearmotorParams", "MotorConstants", "motor_constants",
    "motor_torque_nm", "reflected_inertia_kg_m2", "PacketError", "SabertoothParams", "clamp_power",
    "motor_packet", "packet", "parse_packet", "power_to_voltage", "signed_power",
]
