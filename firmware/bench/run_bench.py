#!/usr/bin/env python3
"""Measures the filter core's cycles on the emulated AVR (the figures of docs/filter.md).

    python3 firmware/bench/run_bench.py [--board uno|mega2560|all] [--json]
    python3 firmware/bench/run_bench.py --profile ID   # cycles per function inside probe ID
    python3 firmware/bench/run_bench.py --profile ID --by instruction   # ... per mnemonic
    python3 firmware/bench/run_bench.py --firmware-profile RATE   # the firmware, per sample

Builds firmware/bench (make) and the emulator (make -C emu), runs bench_core.elf
(fixahrs.bench.core_probes, which `fixahrs bench` uses too) and prints
the GPIOR0 probes the emulator counts: 1 = update 9-DOF, 2 = update 6-DOF, 3 = angles
(cycles of the call, 16 MHz). --profile uses firmware/bench/avr_profile.c (libsimavr) and
avr-nm to attribute the cycles of one probe to functions (or, with --by instruction,
avr-objdump to attribute them to mnemonics: docs/filter.md's table of where they go).
--firmware-profile runs the firmware itself at that rate (fixahrs.bench.rate_trial, the
emulator's --profile) and charges every cycle from its first sample on to a function,
per sample: the interrupts, the main loop and the time asleep.
"""
import argparse
import bisect
import collections
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NAMES = {"1": "update, 9-DOF (zeta, distortion comp.)", "2": "update, 6-DOF", "3": "angles",
         "4": "update, 9-DOF, dt alternating (10013, 10014 us)",
         "5": "update, 9-DOF, 1 kHz, field renewed every 10th"}
MCU = {"uno": "atmega328p", "mega2560": "atmega2560"}


def make(*args):
    subprocess.run(["make", "-s", "--no-print-directory", *args], cwd=ROOT, check=True)


def measure(board):
    from fixahrs.bench import core_probes  # builds firmware/bench and the emulator

    return core_probes(board)


def mnemonics(elf):
    """Address -> mnemonic of every instruction of the ELF."""
    out = {}
    dis = subprocess.run(["avr-objdump", "-d", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    for line in dis.splitlines():
        m = re.match(r"\s+([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*([a-z]+)", line)
        if m:
            out[int(m.group(1), 16)] = m.group(2)
    return out


def attribute(elf, rows, by="function"):
    """Counter of the cycles of (address, cycles) rows by function (avr-nm) or by
    instruction mnemonic (avr-objdump)."""
    agg = collections.Counter()
    if by == "instruction":
        ops = mnemonics(elf)
        for pc, c in rows:
            agg[ops.get(pc, "?")] += c
        return agg
    syms = []
    for line in subprocess.run(["avr-nm", "-C", "-n", "-S", str(elf)], capture_output=True,
                               text=True).stdout.splitlines():
        p = line.split(None, 3)
        if len(p) == 4 and p[2] in "tTwW":
            syms.append((int(p[0], 16), int(p[1], 16), p[3]))
    starts = [s[0] for s in syms]
    for pc, c in rows:
        i = bisect.bisect_right(starts, pc) - 1
        agg[syms[i][2] if i >= 0 and pc < syms[i][0] + syms[i][1] else "?"] += c
    return agg


def profile(board, probe, by="function"):
    make("-C", "firmware/bench", f"BOARD={board}", "all", "profiler")
    elf = ROOT / "build" / "bench" / board / "bench_core.elf"
    res = subprocess.run([str(ROOT / "build" / "bench" / "avr_profile"), MCU[board], str(elf),
                          str(probe)], capture_output=True, text=True, check=True)
    calls = int(res.stderr.split()[2])
    rows = [tuple(map(int, line.split())) for line in res.stdout.splitlines()]
    agg = attribute(elf, rows, by)
    print(res.stderr.strip())
    for name, c in agg.most_common(25 if by == "function" else 60):
        print(f"{c / calls:9.1f}  {name}")


def firmware_profile(board, rate_hz, seconds, by="function"):
    """The firmware itself at rate_hz (`fixahrs bench`'s rate trial), every cycle from its
    first sample on charged to a function, per sample; the time asleep on its own line."""
    import tempfile

    from fixahrs.bench import ensure_firmware, rate_trial

    with tempfile.TemporaryDirectory(prefix="fixahrs-profile-") as tmp:
        out = Path(tmp) / "profile.txt"
        t = rate_trial(board, rate_hz, seconds=seconds, profile=out)
        rows = [(int(a, 16), int(c)) for a, c in (line.split() for line in
                                                    out.read_text().splitlines())]
    n = t["sample_cycles"]["count"]
    agg = attribute(ensure_firmware(board), rows, by)
    awake = sum(agg.values())
    total = awake / t["awake_share"]
    agg["(asleep)"] = total - awake
    print(f"{board} at {rate_hz} Hz, {n} samples over {seconds:g} s: per sample, of "
          f"{total / n:.0f} cycles (awake {100 * t['awake_share']:.1f} %)")
    for name, c in agg.most_common(30):
        print(f"{c / n:9.1f}  {name}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--board", default="all", choices=["uno", "mega2560", "all"])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--profile", type=int)
    ap.add_argument("--by", default="function", choices=["function", "instruction"])
    ap.add_argument("--firmware-profile", type=int, metavar="RATE")
    ap.add_argument("--seconds", type=float, default=5.0, help="with --firmware-profile")
    a = ap.parse_args()
    boards = ["uno", "mega2560"] if a.board == "all" else [a.board]
    if a.profile:
        profile(boards[0], a.profile, a.by)
        return
    if a.firmware_profile:
        firmware_profile(boards[0], a.firmware_profile, a.seconds, a.by)
        return
    res = {b: measure(b) for b in boards}
    if a.json:
        json.dump(res, sys.stdout, indent=1)
        print()
        return
    print("| probe | " + " | ".join(f"{b} median (min..max)" for b in boards) + " |")
    print("|---|" + "---|" * len(boards))
    for pid, name in NAMES.items():
        cells = [f"{res[b][pid]['median']} ({res[b][pid]['min']}..{res[b][pid]['max']})"
                 for b in boards]
        print(f"| {pid} {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
