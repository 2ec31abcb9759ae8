"""pty_host.py MODE PATH -- the host side of the pty self-tests (standard library only).

It opens the emulator's pty the way a serial program opens a board's port (raw, 115200) and
prints PASS/FAIL lines; exit 0 when all passed.

  echo PATH    (st_echo, --realtime) opening resets the AVR (its banner shows MCUSR.EXTRF);
               200 bytes sent come back intact, no faster than the line; a second opening
               resets it again.
  stream PATH  (st_stream, not realtime) reading slowly loses nothing: after the banner the
               bytes count 0, 1, 2, ... without a gap, however far the emulator had to wait.
"""
import os
import random
import select
import sys
import termios
import time
import tty

CHAR_S = 10 / 117647  # U2X, UBRR=16: the line's character time


def open_port(path):
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    attrs = termios.tcgetattr(fd)
    attrs[4] = attrs[5] = termios.B115200
    termios.tcsetattr(fd, termios.TCSANOW, attrs)
    return fd


def read_until(fd, want, timeout_s):
    data, end = b"", time.monotonic() + timeout_s
    while want not in data and time.monotonic() < end:
        if select.select([fd], [], [], 0.05)[0]:
            data += os.read(fd, 4096)
    return data


def read_n(fd, n, timeout_s):
    data, end = b"", time.monotonic() + timeout_s
    while len(data) < n and time.monotonic() < end:
        if select.select([fd], [], [], 0.05)[0]:
            data += os.read(fd, n - len(data))
    return data


fails = 0


def check(name, ok, detail=""):
    global fails
    print(("PASS " if ok else "FAIL ") + name + ("" if ok else "  " + detail))
    fails += not ok


def banner(fd):
    line = read_until(fd, b"\n", 2.0)
    return line.split(b"BOOT mcusr=")[-1].strip()


def echo(path):
    fd = open_port(path)
    mcusr = banner(fd)
    check("open: the AVR restarts with EXTRF", int(mcusr or b"0", 16) & 0x02, repr(mcusr))
    out = bytes(random.Random(4).randrange(256) for _ in range(200))
    t0 = time.monotonic()
    os.write(fd, out)
    back = read_n(fd, len(out), 3.0)
    dt = time.monotonic() - t0
    check("200 bytes echoed intact", back == out, "%d bytes back" % len(back))
    check("no faster than the line: %.1f ms for %.1f ms of characters" % (
        dt * 1e3, len(out) * CHAR_S * 1e3), dt >= 0.95 * len(out) * CHAR_S)
    os.close(fd)
    fd = open_port(path)
    check("a second opening resets it again", banner(fd)[-2:] == mcusr[-2:])
    os.close(fd)


def stream(path):
    fd = open_port(path)
    got = read_until(fd, b"BOOT\n", 2.0)
    check("banner", b"BOOT\n" in got, repr(got[:40]))
    data = got.split(b"BOOT\n", 1)[-1]
    # not reading: the pty fills (its kernel buffers take most of a wall second at the
    # emulator's speed), then the emulator waits
    time.sleep(2.0)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:      # then slowly
        if select.select([fd], [], [], 0.05)[0]:
            data += os.read(fd, 512)
        time.sleep(0.01)
    os.close(fd)
    bad = next((i for i, b in enumerate(data) if b != i % 256), None)
    check("%d bytes, counting without a gap" % len(data), bad is None and len(data) > 10000,
          "byte %s" % bad)


if __name__ == "__main__":
    {"echo": echo, "stream": stream}[sys.argv[1]](sys.argv[2])
    sys.exit(1 if fails else 0)
