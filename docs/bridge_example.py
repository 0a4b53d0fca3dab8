"""Pack and unpack teleop bridge packets (docs/BRIDGE.md) with the standard library only.

    python3 bridge_example.py pack Stylus 7 1000 -4.5 2.0   # prints the packet in hex
    python3 bridge_example.py unpack 544c4252...            # prints kind seq t_us fields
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


if __name__ == "__main__":
    if sys.argv[1:2] == ["pack"]:
        kind, seq, t_us, *values = sys.argv[2:]
        print(pack(kind, int(seq), int(t_us), *map(float, values)).hex())
    elif sys.argv[1:2] == ["unpack"]:
        name, seq, t_us, values = unpack(bytes.fromhex(sys.argv[2]))
        print(name, seq, t_us, *(repr(v) for v in values.values()))
    else:
        sys.exit(__doc__)
