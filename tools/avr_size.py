#!/usr/bin/env python3
"""Print an AVR ELF's flash and RAM use against the MCU's capacity.

flash = .text + .data (initialised data is stored in flash and copied to RAM at boot);
RAM = .data + .bss + .noinit + the bytes the firmware keeps outside any section (its
symbol fx_ram_top_reserved: the transmit ring in RAM's top page, above the stack): static
use; the stack comes on top at run time.
"""
import argparse
import json
import subprocess
import sys

CAPACITY = {"atmega328p": (32768, 2048), "atmega2560": (262144, 8192)}


def sections(elf: str) -> dict[str, int]:
    out = subprocess.run(["avr-size", "-A", elf], check=True, capture_output=True, text=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


def reserved(elf: str) -> int:
    """fx_ram_top_reserved's value (an absolute symbol), 0 without one."""
    out = subprocess.run(["avr-nm", elf], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == "fx_ram_top_reserved":
            return int(parts[0], 16)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--mcu", required=True, choices=sorted(CAPACITY))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--app-flash", type=int, help="flash below the bootloader (default: all)")
    ap.add_argument("elf")
    a = ap.parse_args()
    s = sections(a.elf)
    flash = s.get(".text", 0) + s.get(".data", 0)
    top = reserved(a.elf)
    ram = s.get(".data", 0) + s.get(".bss", 0) + s.get(".noinit", 0) + top
    flash_cap, ram_cap = CAPACITY[a.mcu]
    if a.app_flash:
        flash_cap = a.app_flash
    if a.json:
        print(json.dumps({"mcu": a.mcu, "flash_bytes": flash, "ram_bytes": ram,
                          "ram_top_reserved_bytes": top}))
    else:
        print(f"{a.mcu}: flash {flash} B ({100 * flash / flash_cap:.1f}% of the {flash_cap} below the bootloader), "
              f"RAM {ram} B ({100 * ram / ram_cap:.1f}% of {ram_cap}) static"
              + (f", {top} B of it at RAM's top" if top else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
