#!/usr/bin/env python3
"""A Foxglove WebSocket viewer (`foxglove.websocket.v1`, PyPI `websockets`) for the daemon's tests.

usage:
  foxglove_ws_client.py read URL MCAP_DIR SCHEMA_DIR TOPIC [TOPIC ...]
  foxglove_ws_client.py stall URL
  foxglove_ws_client.py print URL TOPIC [TOPIC ...]

Both connect offering the subprotocol, check the server selects it, read the server info and
the advertisements, subscribe, and make sure the server has taken the subscription (a ping sent
after it, answered by a pong) before printing `subscribed` on a line of its own: the test starts
the simulator only then.

`read` subscribes to TOPICs and reads every message until the server closes the connection
(the daemon has stopped, its files are finished). Then it checks that

1. a connection without the subprotocol is refused;
2. every message validates against the JSON Schema its channel advertised, and a `foxglove.*`
   message also against npm's `@foxglove/schemas` (SCHEMA_DIR, as check_foxglove.py uses it);
3. each advertised schema is the one the MCAP files in MCAP_DIR carry for that topic;
4. the messages received on each topic are the MCAP files' messages on it: same count, same
   log times, the same bytes, in the order written.

It prints a JSON report (counts per topic, errors) and exits 1 when there is an error.

`print` subscribes to TOPICs and prints each message it gets as a JSON line
(`{"topic": ..., "log_time_ns": ..., "message": ...}`, the message checked against its
advertised schema)
until the server closes the connection; it exits 1 when a message does not validate.

`stall` subscribes to every channel with a tiny socket receive buffer, then never reads again
(it waits for its standard input to close): the slow viewer whose drops the daemon counts.
"""

import glob
import json
import os
import socket
import struct
import sys
from urllib.parse import urlparse

import jsonschema
from mcap.reader import make_reader
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.websocket.v1"


def handshake(ws, topics):
    """Server info, then advertisements until every topic is known; returns channels by id."""
    if ws.subprotocol != SUBPROTOCOL:
        raise SystemExit(f"the server selected subprotocol {ws.subprotocol!r}")
    info = json.loads(ws.recv())
    if info.get("op") != "serverInfo":
        raise SystemExit(f"first message is not serverInfo: {info}")
    channels = {}
    while True:
        msg = json.loads(ws.recv())
        if msg.get("op") == "advertise":
            for c in msg["channels"]:
                channels[c["id"]] = c
        known = {c["topic"] for c in channels.values()}
        if topics is None or all(t in known for t in topics):
            return channels


def subscribe(ws, channels, topics):
    subs = {}
    requests = []
    for i, (cid, c) in enumerate(sorted(channels.items())):
        if topics is None or c["topic"] in topics:
            subs[i] = c
            requests.append({"id": i, "channelId": cid})
    ws.send(json.dumps({"op": "subscribe", "subscriptions": requests}))
    # the server reads in order: once it answers a ping sent after the subscription, it has it
    ws.ping().wait()
    print("subscribed", flush=True)
    return subs


def mcap_topics(mcap_dir, topics):
    """Per topic: the schema text and the (log time, bytes) of every message, over the files,
    in the order written (the order a viewer gets them: a trajectory finished at shutdown may
    end before one written earlier)."""
    out = {t: {"schema": None, "messages": []} for t in topics}
    files = sorted(glob.glob(os.path.join(mcap_dir, "*.mcap")))
    for path in files:
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(
                topics=topics, log_time_order=False
            ):
                o = out[channel.topic]
                o["schema"] = schema.data.decode()
                o["messages"].append((message.log_time, bytes(message.data)))
    return files, out


def read(url, mcap_dir, schema_dir, topics):
    errors = []

    def err(text):
        if len(errors) < 50:
            errors.append(text)

    try:
        connect(url, open_timeout=None).close()
        err("a connection without the subprotocol was accepted")
    except InvalidStatus as e:
        if e.response.status_code != 400:
            err(f"refused with {e.response.status_code}, not 400")

    npm = {}
    for name in os.listdir(schema_dir):
        if name.endswith(".json"):
            with open(os.path.join(schema_dir, name)) as f:
                npm["foxglove." + name[: -len(".json")]] = jsonschema.Draft202012Validator(
                    json.load(f)
                )

    received = {t: [] for t in topics}
    with connect(
        url, subprotocols=[SUBPROTOCOL], open_timeout=None, max_size=None, ping_interval=None
    ) as ws:
        channels = handshake(ws, topics)
        subs = subscribe(ws, channels, topics)
        validators = {}
        for sid, c in subs.items():
            if c["encoding"] != "json" or c.get("schemaEncoding") != "jsonschema":
                err(f"{c['topic']}: encoding {c['encoding']}, schema {c.get('schemaEncoding')}")
            validators[sid] = jsonschema.Draft202012Validator(json.loads(c["schema"]))
        try:
            while True:
                m = ws.recv()
                if isinstance(m, str):
                    op = json.loads(m)
                    if op.get("op") == "status" and op.get("level", 0) >= 1:
                        err(f"status from the server: {op}")
                    continue
                opcode, sid, log_ns = struct.unpack_from("<BIQ", m)
                if opcode != 1 or sid not in subs:
                    err(f"binary message opcode {opcode}, subscription {sid}")
                    continue
                c = subs[sid]
                payload = m[13:]
                value = json.loads(payload)
                for e in validators[sid].iter_errors(value):
                    err(f"{c['topic']}: {e.message} at {list(e.absolute_path)}")
                    break
                if c["schemaName"].startswith("foxglove."):
                    v = npm.get(c["schemaName"])
                    if v is None:
                        err(f"{c['schemaName']} is not in @foxglove/schemas")
                    else:
                        for e in v.iter_errors(value):
                            err(f"{c['topic']} (npm schema): {e.message}")
                            break
                received[c["topic"]].append((log_ns, bytes(payload)))
        except ConnectionClosed:
            pass

    files, recorded = mcap_topics(mcap_dir, topics)
    if not files:
        err(f"no MCAP files in {mcap_dir}")
    by_topic = {c["topic"]: c for c in subs.values()}
    for t in topics:
        r, m = received[t], recorded[t]
        if m["schema"] is not None and by_topic[t]["schema"] != m["schema"]:
            err(f"{t}: the advertised schema is not the file's")
        if len(r) != len(m["messages"]):
            err(f"{t}: received {len(r)} messages, the files have {len(m['messages'])}")
        else:
            for i, (a, b) in enumerate(zip(r, m["messages"])):
                if a != b:
                    err(f"{t}: message {i} differs from the file's (log time {a[0]} vs {b[0]})")
                    break
    print(
        json.dumps(
            {
                "received": {t: len(v) for t, v in received.items()},
                "files": files,
                "errors": errors,
            }
        ),
        flush=True,
    )
    return 1 if errors else 0


def print_topics(url, topics):
    # no keepalive: a viewer busy validating stops reading its socket, and would miss the pong
    with connect(
        url, subprotocols=[SUBPROTOCOL], open_timeout=None, max_size=None, ping_interval=None
    ) as ws:
        channels = handshake(ws, topics)
        subs = subscribe(ws, channels, topics)
        validators = {
            sid: jsonschema.Draft202012Validator(json.loads(c["schema"])) for sid, c in subs.items()
        }
        try:
            while True:
                m = ws.recv()
                if isinstance(m, str):
                    continue
                opcode, sid, log_ns = struct.unpack_from("<BIQ", m)
                if opcode != 1 or sid not in subs:
                    raise SystemExit(f"binary message opcode {opcode}, subscription {sid}")
                value = json.loads(m[13:])
                topic = subs[sid]["topic"]
                for e in validators[sid].iter_errors(value):
                    raise SystemExit(f"{topic}: {e.message} at {list(e.absolute_path)}")
                line = {"topic": topic, "log_time_ns": log_ns, "message": value}
                print(json.dumps(line), flush=True)
        except ConnectionClosed:
            pass
    return 0


def stall(url):
    u = urlparse(url)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    # a tiny receive window, set before connecting: the server's socket fills at once
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((u.hostname, u.port))
    ws = connect(url, sock=sock, subprotocols=[SUBPROTOCOL], open_timeout=None, max_queue=4)
    channels = handshake(ws, None)
    subscribe(ws, channels, None)
    # never read again: websockets stops reading the socket once 4 messages wait unread
    sys.stdin.read()
    sock.close()
    return 0


def main(argv):
    if len(argv) >= 6 and argv[1] == "read":
        return read(argv[2], argv[3], argv[4], argv[5:])
    if len(argv) >= 4 and argv[1] == "print":
        return print_topics(argv[2], argv[3:])
    if len(argv) == 3 and argv[1] == "stall":
        return stall(argv[2])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
