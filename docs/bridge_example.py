"""Pack and unpack teleop bridge packets (docs/BRIDGE.md) with the standard library only, and
the rule a device follows when its station falls silent.

    python3 bridge_example.py pack Stylus 7 1000 -4.5 2.0   # prints the packet in hex
    python3 bridge_example.py unpack 544c4252...            # prints kind seq t_us fields
    python3 bridge_example.py haptic 1000=2.0 1000 2000     # T=F: Force F heard at T µs;
                                                            # T: print the force at T
    python3 bridge_example.py robot 0=2.0 0@1.5 60000@1.8   # T=X: Command X heard at T µs;
                                                            # T@X: print the target at T, tool at X
"""
import math
import struct
import sys

MAGIC, VERSION = b"TLBR", 1
HEADER = "<4sBBHQQ"  # magic, version, kind, reserved (0), seq, t_us: 24 bytes
KINDS = {  # name: (code, field names); every field is a little-endian f64
    "Stylus": (1, ("x_mm", "v_mm_s")),
    "Force": (2, ("f_n",)),
    "RobotState": (3, ("x_mm", "v_mm_s", "f_n")),
    "Command": (4, ("x_cmd_mm",)),
}
BY_CODE = {code: (name, fields) for name, (code, fields) in KINDS.items()}
SILENCE_US = 50_000  # no valid packet from the station for longer than this: it is silent
RAMP_N_PER_MS = 0.5  # a haptic device's force changes by at most this much per ms


def pack(kind, seq, t_us, *values):
    code, fields = KINDS[kind]
    assert len(values) == len(fields), f"{kind} has fields {fields}"
    return struct.pack(HEADER + "d" * len(fields), MAGIC, VERSION, code, 0, seq, t_us, *values)


def unpack(data):
    """(kind, seq, t_us, {field: value}); raises ValueError on anything a station refuses
    except the range limits, which are the receiver's configuration."""
    if len(data) < 24:
        raise ValueError(f"packet of {len(data)} bytes is shorter than the 24-byte header")
    magic, version, code, reserved, seq, t_us = struct.unpack_from(HEADER, data)
    if magic != MAGIC or version != VERSION or reserved != 0 or code not in BY_CODE:
        raise ValueError(f"not a version-{VERSION} bridge packet: {data[:8].hex()}")
    name, fields = BY_CODE[code]
    if len(data) != 24 + 8 * len(fields):
        raise ValueError(f"{name} packet of {len(data)} bytes, expected {24 + 8 * len(fields)}")
    values = struct.unpack_from("<" + "d" * len(fields), data, 24)
    for field, value in zip(fields, values):
        if not math.isfinite(value):
            raise ValueError(f"{name}.{field} is {value}, expected a finite number")
    return name, seq, t_us, dict(zip(fields, values))


def silent(heard_us, t_us):
    return heard_us is None or t_us - heard_us > SILENCE_US


class HapticOutput:
    """The force a haptic device renders: heard() for each valid Force as it arrives, at() on
    every tick of the device's loop (µs on its own clock). The newest Force; 0 N once the
    station is silent; never changing faster than RAMP_N_PER_MS."""

    def __init__(self):
        self.heard_us, self.goal_n, self.f_n, self.at_us = None, 0.0, 0.0, None

    def heard(self, t_us, f_n):
        self.heard_us, self.goal_n = t_us, f_n

    def at(self, t_us):
        goal_n = 0.0 if silent(self.heard_us, t_us) else self.goal_n
        elapsed_us = 0 if self.at_us is None else max(0, t_us - self.at_us)
        step_n = RAMP_N_PER_MS * elapsed_us / 1000.0
        self.f_n += max(-step_n, min(step_n, goal_n - self.f_n))
        self.at_us = t_us
        return self.f_n


class RobotTarget:
    """The target a robot controller's position loop follows: heard() for each valid Command
    as it arrives, at() on every tick with the measured tool position x_mm. The newest
    Command; once the station is silent (or before its first), where the tool was, held."""

    def __init__(self):
        self.heard_us, self.command_mm, self.hold_mm = None, 0.0, None

    def heard(self, t_us, x_cmd_mm):
        self.heard_us, self.command_mm = t_us, x_cmd_mm

    def at(self, t_us, x_mm):
        if silent(self.heard_us, t_us):
            if self.hold_mm is None:
                self.hold_mm = x_mm
            return self.hold_mm
        self.hold_mm = None
        return self.command_mm


def replay(device, events):
    """Feeds `T=V` (a packet heard) and `T` or `T@X` (an output) events; prints the outputs."""
    out = []
    for event in events:
        if "=" in event:
            t_us, value = event.split("=")
            device.heard(int(t_us), float(value))
        elif "@" in event:
            t_us, x_mm = event.split("@")
            out.append(device.at(int(t_us), float(x_mm)))
        else:
            out.append(device.at(int(event)))
    print(*(repr(v) for v in out))


if __name__ == "__main__":
    if sys.argv[1:2] == ["pack"]:
        kind, seq, t_us, *values = sys.argv[2:]
        print(pack(kind, int(seq), int(t_us), *map(float, values)).hex())
    elif sys.argv[1:2] == ["unpack"]:
        name, seq, t_us, values = unpack(bytes.fromhex(sys.argv[2]))
        print(name, seq, t_us, *(repr(v) for v in values.values()))
    elif sys.argv[1:2] == ["haptic"]:
        replay(HapticOutput(), sys.argv[2:])
    elif sys.argv[1:2] == ["robot"]:
        replay(RobotTarget(), sys.argv[2:])
    else:
        sys.exit(__doc__)
