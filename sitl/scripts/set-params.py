#!/usr/bin/env python3
"""Set (or with --check, only verify) autopilot parameters from a 'NAME VALUE' file over MAVLink.

Works with ArduPilot (C-cast float encoding) and PX4 (byte-wise encoding of integer parameters):
each parameter's type is read first, the value is sent with PARAM_SET, and the PARAM_VALUE echo
is compared. Exit status 0 when every parameter holds its value.

    set-params.py udpout:127.0.0.1:18570 sitl/params/px4-mavins.params
    set-params.py --check tcp:127.0.0.1:5760 sitl/params/ardupilot-mavins.parm
"""
import argparse
import os
import struct
import sys

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

INT_TYPES = {
    mavutil.mavlink.MAV_PARAM_TYPE_UINT8: "<B", mavutil.mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavutil.mavlink.MAV_PARAM_TYPE_UINT16: "<H", mavutil.mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavutil.mavlink.MAV_PARAM_TYPE_UINT32: "<I", mavutil.mavlink.MAV_PARAM_TYPE_INT32: "<i",
}


def read_file(path):
    params = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.replace(",", " ").split()
            if len(parts) != 2:
                sys.exit(f"{path}:{n}: expected 'NAME VALUE', got {line!r}")
            params.append((parts[0], float(parts[1])))
    return params


def decode(msg, bytewise):
    fmt = INT_TYPES.get(msg.param_type)
    if bytewise and fmt:
        raw = struct.pack("<f", msg.param_value)[: struct.calcsize(fmt)]
        return float(struct.unpack(fmt, raw)[0])
    return msg.param_value


def encode(value, ptype, bytewise):
    fmt = INT_TYPES.get(ptype)
    if bytewise and fmt:
        raw = struct.pack(fmt, int(round(value))).ljust(4, b"\0")
        return struct.unpack("<f", raw)[0]
    return value


def read_param(m, name, bytewise, timeout=3.0):
    for _ in range(3):
        m.mav.param_request_read_send(m.target_system, m.target_component, name.encode(), -1)
        msg = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=timeout,
                           condition=f"PARAM_VALUE.param_id=='{name}'")
        if msg is not None:
            return msg, decode(msg, bytewise)
    return None, None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("connection")
    ap.add_argument("file")
    ap.add_argument("--check", action="store_true", help="only read and compare")
    a = ap.parse_args()
    wanted = read_file(a.file)
    m = mavutil.mavlink_connection(a.connection, source_system=254, source_component=190)
    hb = m.wait_heartbeat(timeout=30)
    if hb is None:
        sys.exit(f"no HEARTBEAT on {a.connection}")
    bytewise = hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    bad = 0
    for name, value in wanted:
        msg, current = read_param(m, name, bytewise)
        if msg is None:
            print(f"{name}: no answer (unknown parameter?)")
            bad += 1
            continue
        if abs(current - value) > 1e-6 * max(1.0, abs(value)) and not a.check:
            m.mav.param_set_send(m.target_system, m.target_component, name.encode(),
                                 encode(value, msg.param_type, bytewise), msg.param_type)
            msg, current = read_param(m, name, bytewise)
        ok = current is not None and abs(current - value) <= 1e-6 * max(1.0, abs(value))
        print(f"{name}: {current} ({'ok' if ok else f'wanted {value}'})")
        bad += 0 if ok else 1
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
