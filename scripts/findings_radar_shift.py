#!/usr/bin/env python3
"""A UDP proxy in front of a trajx-rs daemon's radar ports that moves one radar's clock ahead.

Issue 22, finding 3 (radar half), for scripts/findings_on_old.sh: waits for the daemon's ready
file (`trajx-rs run --ready-file`), opens one loopback socket per radar and writes a ready file
of its own (the daemon's cameras, its sockets in place of the radars) for `trajx-rs sim stream
--ready`. Every datagram is forwarded unchanged to the daemon's radar port, except ARS548 object
lists (method 329) whose time stamp lies `--from-secs` .. `--from-secs + --for-secs` after the
first object list's: their `Timestamp_Seconds` (u32 big-endian at byte 40, see
/work/shared/specs/ars548-udp.md section 4.2) is moved `--ahead-secs` ahead. The list's CRC
(bytes 16..24) is reserved and validated by nobody, so nothing else changes.

Ends after `--idle-secs` without a datagram (once one came) and prints one line:
`radar proxy: forwarded N datagrams; M object lists stamped A..B s into the stream moved S s
ahead`.
"""

import argparse
import json
import os
import selectors
import socket
import struct
import sys
import time

OBJECT_LIST = 329
SECONDS_AT = 40
NANOS_AT = 36


def wait_for(path, timeout_secs):
    end = time.monotonic() + timeout_secs
    while time.monotonic() < end:
        if os.path.exists(path) and os.path.getsize(path) > 0:
            try:
                with open(path) as f:
                    return json.load(f)
            except json.JSONDecodeError:
                pass  # being written
        time.sleep(0.01)
    sys.exit(f"radar proxy: no ready file {path} after {timeout_secs} s")


def addr(text):
    host, port = text.rsplit(":", 1)
    return host, int(port)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ready", required=True, help="the daemon's ready file")
    ap.add_argument("--out", required=True, help="the ready file to write for the sender")
    ap.add_argument("--ahead-secs", type=int, default=5)
    ap.add_argument("--from-secs", type=float, default=10.0)
    ap.add_argument("--for-secs", type=float, default=10.0)
    ap.add_argument("--idle-secs", type=float, default=3.0)
    ap.add_argument("--timeout-secs", type=float, default=120.0, help="at most this long in all")
    a = ap.parse_args()

    ready = wait_for(a.ready, 30.0)
    sel = selectors.DefaultSelector()
    out = {"radars": {}, "cameras": ready.get("cameras", {})}
    for sensor, target in ready.get("radars", {}).items():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        s.bind(("127.0.0.1", 0))
        sel.register(s, selectors.EVENT_READ, addr(target))
        out["radars"][sensor] = "%s:%d" % s.getsockname()
    tmp = a.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f)
    os.replace(tmp, a.out)

    send = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = None
    forwarded = shifted = 0
    last = None
    start = time.monotonic()
    while time.monotonic() - start < a.timeout_secs:
        events = sel.select(timeout=0.2)
        if not events:
            if last is not None and time.monotonic() - last > a.idle_secs:
                break
            continue
        for key, _ in events:
            data, _src = key.fileobj.recvfrom(65536)
            last = time.monotonic()
            if len(data) > 45 and struct.unpack_from(">HH", data, 0) == (0, OBJECT_LIST):
                nanos, secs = struct.unpack_from(">II", data, NANOS_AT)
                t = secs + nanos * 1e-9
                if t0 is None:
                    t0 = t
                if a.from_secs <= t - t0 < a.from_secs + a.for_secs:
                    data = bytearray(data)
                    struct.pack_into(">I", data, SECONDS_AT, secs + a.ahead_secs)
                    shifted += 1
            send.sendto(bytes(data), key.data)
            forwarded += 1
    print(
        f"radar proxy: forwarded {forwarded} datagrams; {shifted} object lists stamped "
        f"{a.from_secs:g}..{a.from_secs + a.for_secs:g} s into the stream moved {a.ahead_secs} s ahead"
    )


if __name__ == "__main__":
    main()
