#!/usr/bin/env python3
"""Holds COUNT idle TCP connections to 127.0.0.1:PORT for at most SECONDS: connects them (again
and again while the port refuses, so they are in from the moment it listens), never sends a
byte, and opens a new one whenever the other side closes one. Loopback only, bounded in count
(at most 2000) and time (at most 600 s). Prints, at the end, how many connections it opened and
how many the other side closed.

    scripts/idle-flood.py PORT [COUNT] [SECONDS]     # defaults: 300, 60
"""
import selectors
import socket
import sys
import time

MAX_COUNT = 2000
MAX_SECONDS = 600


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    port = int(sys.argv[1])
    count = min(int(sys.argv[2]) if len(sys.argv) > 2 else 300, MAX_COUNT)
    seconds = min(float(sys.argv[3]) if len(sys.argv) > 3 else 60.0, MAX_SECONDS)
    if not 0 < port < 65536:
        sys.exit(f"idle-flood: port {port} is not a TCP port")
    until = time.monotonic() + seconds
    sel = selectors.DefaultSelector()
    held, opened, closed_by_peer, refused = 0, 0, 0, 0
    while time.monotonic() < until:
        while held < count and time.monotonic() < until:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            try:
                s.connect(("127.0.0.1", port))
            except OSError:
                s.close()
                refused += 1
                time.sleep(0.01)
                continue
            s.setblocking(False)
            sel.register(s, selectors.EVENT_READ)
            held += 1
            opened += 1
        for key, _ in sel.select(timeout=0.05):
            s = key.fileobj
            try:
                data = s.recv(4096)
            except OSError:
                data = b""
            if not data:  # closed by the other side (or reset): open another one
                sel.unregister(s)
                s.close()
                held -= 1
                closed_by_peer += 1
    for key in list(sel.get_map().values()):
        key.fileobj.close()
    print(f"idle-flood: {opened} opened, {closed_by_peer} closed by the other side, {refused} refused, "
          f"{count} held for {seconds:.0f} s")


if __name__ == "__main__":
    main()
