"""A third-party reader of the motor controllers' candump fixtures:
python-can's `CanutilsLogReader` reads tests/data/braking-vesc.candump and
braking-odrive.candump, and this file decodes the VESC and ODrive fields
with its own `struct` layouts (from the firmware: vedderb/bldc
comm/comm_can.c, odriverobotics/ODrive can_simple.cpp), not with datcos's
decoders. A layout mistake on datcos's side (an offset, a byte order, a
scale) then shows as frames that disagree with each other or with the
physics of the run: the speed the `braking` scenario drives (1.2 m/s, then
a stop), each controller's current following its command, an ODrive's
speed the rate of its own position. Exits non-zero on the first that does
not hold."""

import statistics
import struct
import sys
from pathlib import Path

import can

ROOT = Path(__file__).resolve().parents[2]

# The simulated robot's drive (datcos-core's defaults, sim/README.md).
POLE_PAIRS = 7.0
GEAR_RATIO = 15.0
WHEEL_RADIUS_M = 0.05
TORQUE_CONSTANT_NM_PER_A = 0.0302
WHEEL_CIRCUMFERENCE_M = 2 * 3.141592653589793 * WHEEL_RADIUS_M
CRUISE_MPS = 1.2


def motor_turns_to_m(turns: float) -> float:
    return turns / GEAR_RATIO * WHEEL_CIRCUMFERENCE_M


def frames(name: str) -> list:
    path = ROOT / "tests/data" / name
    out = list(can.CanutilsLogReader(str(path)))
    if not out:
        sys.exit(f"{name}: no frames read")
    return out


def check(condition: bool, message: str) -> None:
    if not condition:
        sys.exit(message)


def check_speed_profile(name: str, speeds: list) -> None:
    """The run cruises near 1.2 m/s, then stops."""
    peak = max(speeds)
    check(0.9 * CRUISE_MPS < peak < 1.3 * CRUISE_MPS, f"{name}: peak {peak:.3f} m/s")
    check(abs(speeds[-1]) < 0.05, f"{name}: still {speeds[-1]:.3f} m/s at the end")


def vesc() -> None:
    status = {1: [], 2: []}
    commands = {1: [], 2: []}
    for msg in frames("braking-vesc.candump"):
        check(msg.is_extended_id, f"VESC id {msg.arbitration_id:#x} is not 29-bit")
        controller, packet = msg.arbitration_id & 0xFF, (msg.arbitration_id >> 8) & 0xFF
        if packet == 9:  # CAN_PACKET_STATUS
            check(msg.dlc == 8, f"STATUS of {controller}: {msg.dlc} bytes")
            erpm, current_x10, duty_x1000 = struct.unpack(">ihh", msg.data)
            speed = motor_turns_to_m(erpm / POLE_PAIRS / 60.0)
            check(abs(duty_x1000) <= 1000, f"duty {duty_x1000 / 1000}")
            status[controller].append((msg.timestamp, speed, current_x10 / 10.0))
        elif packet == 1:  # CAN_PACKET_SET_CURRENT
            check(msg.dlc == 4, f"SET_CURRENT to {controller}: {msg.dlc} bytes")
            (current_x1000,) = struct.unpack(">i", msg.data)
            commands[controller].append((msg.timestamp, current_x1000 / 1000.0))
        else:
            sys.exit(f"VESC packet {packet} is not in the fixture's layout")
    for controller in (1, 2):
        rows = status[controller]
        check(len(rows) >= 1250, f"VESC {controller}: {len(rows)} STATUS frames")
        check_speed_profile(f"VESC {controller}", [s for _, s, _ in rows])
        # The current loop holds the command within the millisecond: each
        # STATUS current (0.1 A, truncated) is the last command give or take
        # the sensor's noise.
        errors = []
        sent = commands[controller]
        k = 0
        for t, _, measured in rows:
            while k + 1 < len(sent) and sent[k + 1][0] <= t:
                k += 1
            if sent and sent[k][0] <= t:
                errors.append(abs(measured - sent[k][1]))
        median = statistics.median(errors)
        check(median < 0.5, f"VESC {controller}: current off its command by {median:.2f} A")
    print(f"VESC: {sum(map(len, status.values()))} STATUS, "
          f"{sum(map(len, commands.values()))} SET_CURRENT frames agree")


def odrive() -> None:
    encoder = {1: [], 2: []}
    iq = {1: [], 2: []}
    torque = {1: [], 2: []}
    heartbeats = 0
    for msg in frames("braking-odrive.candump"):
        check(not msg.is_extended_id, f"ODrive id {msg.arbitration_id:#x} is not 11-bit")
        node, command = msg.arbitration_id >> 5, msg.arbitration_id & 0x1F
        if command == 0x01:  # Heartbeat
            axis_error, axis_state = struct.unpack("<IB", msg.data[:5])
            check(axis_error == 0 and axis_state == 8, f"node {node}: {axis_error} {axis_state}")
            heartbeats += 1
        elif command == 0x09:  # Get_Encoder_Estimates
            pos, vel = struct.unpack("<ff", msg.data)
            encoder[node].append((msg.timestamp, motor_turns_to_m(pos), motor_turns_to_m(vel)))
        elif command == 0x14:  # Get_Iq
            setpoint, measured = struct.unpack("<ff", msg.data)
            iq[node].append((setpoint, measured))
        elif command == 0x0E:  # Set_Input_Torque
            check(msg.dlc == 4, f"Set_Input_Torque to {node}: {msg.dlc} bytes")
            (nm,) = struct.unpack("<f", msg.data)
            torque[node].append(nm / TORQUE_CONSTANT_NM_PER_A)
        else:
            sys.exit(f"ODrive command {command:#x} is not in the fixture's layout")
    check(heartbeats >= 48, f"{heartbeats} heartbeats in 2.5 s")
    for node in (1, 2):
        rows = encoder[node]
        check(len(rows) >= 1250, f"ODrive {node}: {len(rows)} encoder frames")
        check_speed_profile(f"ODrive {node}", [v for _, _, v in rows])
        # The speed is the rate of the position, over 10 frames (20 ms).
        off = []
        for (t0, p0, _), (t1, p1, _), mid in zip(rows, rows[10:], rows[5:]):
            off.append(abs((p1 - p0) / (t1 - t0) - mid[2]))
        median = statistics.median(off)
        check(median < 0.02, f"ODrive {node}: speed off its position's rate by {median:.3f} m/s")
        # The measured Iq follows its setpoint, and the setpoint is the
        # torque commanded before it.
        check(statistics.median(abs(s - m) for s, m in iq[node]) < 0.5, f"ODrive {node}: Iq")
        commanded = torque[node]
        setpoints = [s for s, _ in iq[node]][1:len(commanded) + 1]
        mismatch = statistics.median(abs(a - b) for a, b in zip(commanded, setpoints))
        check(mismatch < 1e-3, f"ODrive {node}: Iq setpoint off the torque command by {mismatch} A")
    print(f"ODrive: {sum(map(len, encoder.values()))} encoder, "
          f"{sum(map(len, torque.values()))} torque frames agree")


if __name__ == "__main__":
    vesc()
    odrive()
