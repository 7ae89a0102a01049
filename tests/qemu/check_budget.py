#!/usr/bin/env python3
"""Flash and static RAM of a firmware image (from arm-none-eabi-size -A), checked against budgets.

Flash = vector table + code + constants + unwind index + init array + .data initialisers.
Static RAM = .data + .bss + .noinit + the reserved stack.
"""
import argparse
import subprocess
import sys

FLASH_SECTIONS = {".isr_vector", ".text", ".ARM.exidx", ".init_array", ".data"}
RAM_SECTIONS = {".data", ".bss", ".noinit", ".stack"}


def sections(size_tool, elf):
    output = subprocess.run([size_tool, "-A", elf], check=True, capture_output=True, text=True).stdout
    result = {}
    for line in output.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            result[parts[0]] = int(parts[1])
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("elf")
    parser.add_argument("--size", default="arm-none-eabi-size", help="size tool")
    parser.add_argument("--flash-budget", type=int, default=96 * 1024, help="bytes (default 96 KiB)")
    parser.add_argument("--ram-budget", type=int, default=48 * 1024, help="bytes (default 48 KiB)")
    parser.add_argument("--report-only", action="store_true", help="print, never fail")
    args = parser.parse_args()
    found = sections(args.size, args.elf)
    flash = sum(found.get(name, 0) for name in FLASH_SECTIONS)
    ram = sum(found.get(name, 0) for name in RAM_SECTIONS)
    name = args.elf.rsplit("/", 1)[-1]
    print(f"budget {name}: flash {flash} B ({flash / 1024:.1f} KiB of {args.flash_budget / 1024:.0f} KiB), "
          f"static RAM {ram} B ({ram / 1024:.1f} KiB of {args.ram_budget / 1024:.0f} KiB, stack "
          f"{found.get('.stack', 0)} B included)")
    if args.report_only:
        return 0
    ok = True
    if flash > args.flash_budget:
        print(f"FAIL: flash {flash} B exceeds the budget of {args.flash_budget} B", file=sys.stderr)
        ok = False
    if ram > args.ram_budget:
        print(f"FAIL: static RAM {ram} B exceeds the budget of {args.ram_budget} B", file=sys.stderr)
        ok = False
    if ".text" not in found or ".isr_vector" not in found:
        print("FAIL: image has no .text or .isr_vector section", file=sys.stderr)
        ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
