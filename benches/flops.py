#!/usr/bin/env python3
"""Executed floating-point arithmetic per pair, from callgrind's per-instruction counts.

    python3 benches/flops.py SMALL.callgrind LARGE.callgrind PAIRS

Both files come from `valgrind --tool=callgrind --dump-instr=yes` of the same command at
two run counts (benches/flops.sh); their difference, divided by the PAIRS (or runs) it
adds, cancels start-up and the once-per-campaign work. Each executed instruction of the
prox-mc binary and of libm is looked up in `objdump -d` and classed by mnemonic: packed
double (two flops per SSE2 instruction, four per AVX one) or scalar double additions,
multiplications, divisions, square roots, minima/maxima, compares, conversions, and the
rest. Prints the counts per pair and the classes' shares of all executed instructions.
"""
import re, subprocess, sys
from collections import defaultdict

def parse(path):
    """(object, address) -> executions, from a callgrind file written with --dump-instr=yes."""
    names, counts = {}, defaultdict(int)
    ob, last, skip_next = None, 0, False
    instr_at, cost_at = None, None
    def name(kind, rest):
        m = re.match(r"\((\d+)\)(?: (.*))?", rest)
        if not m:  # written without name compression
            return rest
        key = (kind, m.group(1))
        if m.group(2):
            names[key] = m.group(2)
        return names.get(key, rest)
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            if not line or line[0] == "#":
                continue
            c = line[0]
            if line.startswith("positions:"):
                positions = line.split()[1:]
                if "instr" not in positions:
                    sys.exit(f"{path}: no instruction positions: record with --dump-instr=yes")
                instr_at, cost_at = positions.index("instr"), len(positions)
                continue
            if c.isalpha():
                key, _, rest = line.partition("=")
                if key == "ob":
                    ob = name("ob", rest)
                elif key == "cob":
                    name("ob", rest)
                elif key == "calls":
                    skip_next = True
                continue
            if c not in "+-*0123456789":
                continue
            parts = line.split()
            if instr_at is None:
                sys.exit(f"{path}: a cost line before the positions: header")
            p = parts[instr_at]
            if p == "*":
                addr = last
            elif p[0] in "+-":
                addr = last + int(p, 0)
            else:
                addr = int(p, 0)
            last = addr
            if skip_next:
                skip_next = False
                continue
            if len(parts) > cost_at:
                counts[(ob, addr)] += int(parts[cost_at])
    return counts

def mnemonics(path):
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", path], capture_output=True, text=True, check=True).stdout
    table = {}
    for line in out.splitlines():
        m = re.match(r"\s+([0-9a-f]+):\s+(\S+)(.*)", line)
        if m:
            operands = m.group(3)
            lanes = 8 if "zmm" in operands else 4 if "ymm" in operands else 2
            mn = m.group(2)
            if mn.startswith(("mov", "vmov")):
                # a move is a load, a store or a register copy (the two-operand SSE2 forms
                # need copies that AVX's three-operand forms do not)
                src, _, dst = operands.strip().rpartition(",")
                mn += " store" if "(" in dst else " load" if "(" in src else " reg-reg"
            table[int(m.group(1), 16)] = (mn, lanes)
    return table

CLASSES = [
    ("packed add/sub", r"v?(add|sub)pd", 1), ("packed mul", r"v?mulpd", 1), ("packed div", r"v?divpd", 1),
    ("packed sqrt", r"v?sqrtpd", 1), ("packed min/max", r"v?(min|max)pd", 1), ("packed fma", r"vf(n)?m(add|sub)\d+pd", 2),
    ("scalar add/sub", r"v?(add|sub)sd", 1), ("scalar mul", r"v?mulsd", 1), ("scalar div", r"v?divsd", 1),
    ("scalar sqrt", r"v?sqrtsd", 1), ("scalar min/max", r"v?(min|max)sd", 1), ("scalar fma", r"vf(n)?m(add|sub)\d+sd", 2),
    ("compares", r"v?(cmp\w*[ps]d|u?comisd)", 0), ("conversions", r"v?cvt\w+", 0),
    ("packed horizontal add/sub", r"v?(hadd|hsub|addsub)pd", 1),
    ("bitwise/blend on vectors", r"v?(and|andn|or|xor|blendv?)pd|vp(and|andn|or|xor)[dq]?|v?pblendvb|vpternlog[dq]", 0),
]

FLOP_CLASSES = ("add", "mul", "div", "sqrt", "min", "fma")  # min/max count one flop per lane

def main():
    small, large, pairs = sys.argv[1], sys.argv[2], float(sys.argv[3])
    a, b = parse(small), parse(large)
    objects = {ob for ob, _ in b if ob and (ob.endswith("/prox-mc") or "libm.so" in ob)}
    tables = {ob: mnemonics(ob) for ob in objects}
    instr, flops, rest = defaultdict(float), defaultdict(float), defaultdict(float)
    total = outside = unknown = 0.0
    for key in set(a) | set(b):
        d = (b.get(key, 0) - a.get(key, 0)) / pairs
        total += d
        ob, addr = key
        if ob not in tables:
            outside += d
            continue
        if addr not in tables[ob]:
            unknown += d
            continue
        mn, lanes = tables[ob][addr]
        for cls, rx, per_lane in CLASSES:
            if re.fullmatch(rx, mn):
                instr[cls] += d
                if any(w in cls for w in FLOP_CLASSES):
                    flops[cls] += d * (lanes if cls.startswith("packed") else 1) * per_lane
                break
        else:
            rest[mn] += d
    print(f"instructions per pair: {total / 1e6:.1f} M (addresses not in objdump: {unknown / 1e6:.2f} M)")
    for cls, _, _ in CLASSES:
        n = instr.get(cls, 0.0)
        if n:
            print(f"  {cls:26s} {n / 1e6:9.2f} M instr {100 * n / total:5.1f}%  {flops.get(cls, 0) / 1e6:9.2f} M flops")
    r = sum(rest.values())
    top = ", ".join(f"{m} {100 * n / total:.1f}%" for m, n in sorted(rest.items(), key=lambda x: -x[1])[:12])
    print(f"  {'other instructions':26s} {r / 1e6:9.2f} M instr {100 * r / total:5.1f}%  ({top})")
    print(f"  {'outside prox-mc and libm':26s} {outside / 1e6:9.2f} M instr {100 * outside / total:5.1f}%  (libc: memcpy, memset)")
    print(f"flops per pair: {sum(flops.values()) / 1e6:.1f} M")

main()
