#!/usr/bin/env python3
"""The call graph of a Thumb ELF, from its disassembly, and what the firmware checks on it.

    callgraph.py reach ELF ROOT [--mcpu CPU]
        The functions reachable from ROOT; every edge into a panic entry point of `core` and
        every reachable function with an indirect call, one per line (`edge CALLER -> PANIC`,
        `indirect FUNCTION`). Exit status 0 when there is none, 1 when there is.

    callgraph.py stack ELF --indirect MAP [--mcpu CPU] [--limit BYTES] [--require FUNCTION]...
        A bound on the stack the firmware can use: the deepest call chain from the reset handler,
        plus, for every other handler in the vector table, its deepest chain and the exception
        frame the core stacks on entry, as if each preempted all the others (the sum is an
        upper bound: handlers of one priority never nest). Exit status 1 when the bound is over
        BYTES, when a chain has no bound (recursion, a frame the disassembly cannot size), when
        MAP does not account for every indirect call and every address-taken function, or when
        a --require'd function is not reached (the walk would then miss calls).

Either exits with status 2 when it cannot read the ELF.

How it reads the ELF (llvm-objdump, llvm-readelf and llvm-nm of LLVM 14, which
scripts/setup-embedded.sh installs):
  - functions: the symbols llvm-objdump names, each up to its symbol size (lld fills the gaps
    between functions with 0xd4d4, which would decode as a branch); ARM mapping symbols (`$t`,
    `$d`) are not functions. An instruction llvm-objdump cannot decode fails the run (a wrong
    --mcpu would otherwise misalign the rest of the function);
  - edges: every direct branch and call (`b`, `bl`, `blx`, `cbz`, `cbnz`, conditional `b<cc>`)
    to the function containing its target. A tail call is an edge too, so a chain that ends in
    one is counted with both frames (an overestimate);
  - indirect calls (`blx rN`, `bx rN` other than `bx lr`): their targets come from MAP
    (`CALLER => TARGET` lines, each entered after reading the call site), checked against the
    functions whose address the image holds — the words and movw/movt pairs the linker
    relocated (the board links with `--emit-relocs`), so a number that merely equals an address
    is not one. MAP's `cut CALLER => CALLEE` lines remove edges that cannot run;
  - a function's frame: the size LLVM records for it in `.stack_sizes` (the board builds with
    `-Z emit-stack-sizes`), checked against the disassembly — every stack-pointer decrement of
    the function summed (`push`, `vpush`, `sub sp`, a pre-indexed store to sp) — and the larger
    of the two is used. A function LLVM did not compile (start-up assembly, compiler builtins)
    has only the disassembly's figure; one that moves sp by a register has no bound.
"""

import argparse
import bisect
import re
import shutil
import subprocess
import sys

PANIC = re.compile(
    r"panicking|panic_bounds_check|slice_index|len_mismatch|unwrap_failed|expect_failed|"
    r"panic_fmt|assert_failed|panic_const|rust_begin_unwind|panic_handler"
)
HEAD = re.compile(r"^([0-9a-f]+) <(.*)>:$")
INSN = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
BRANCH = re.compile(r"^(b|bl|blx|cbz|cbnz|b[a-z]{2})(\.w|\.n)?$")
CONDITIONS = {"eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt",
              "gt", "le"}
# Cortex-M exception entry with the FPU on: 26 words (R0-R3, R12, LR, PC, xPSR, S0-S15, FPSCR,
# a reserved word) and up to one word of alignment.
EXCEPTION_FRAME = 26 * 4 + 4


def die(message):
    """A run that could not read the ELF: exit status 2, apart from a check's 1."""
    print(f"callgraph: {message}", file=sys.stderr)
    sys.exit(2)


def tool(name):
    path = shutil.which(f"{name}-14") or shutil.which(name)
    if not path:
        die(f"{name} not found (apt-get install llvm-14; scripts/setup-embedded.sh does)")
    return path


def run(*args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def regs(listing):
    """The bytes a register list `{r4, r5, lr}` or `{d8, d9}` occupies."""
    n = 0
    for item in listing.strip("{} ").split(","):
        item = item.strip()
        bounds = re.match(r"([rsd])(\d+)-[rsd](\d+)$", item)
        kind, count = (bounds.group(1), int(bounds.group(3)) - int(bounds.group(2)) + 1) \
            if bounds else (item[:1], 1)
        n += count * (8 if kind == "d" else 4)
    return n


class Image:
    """Functions, direct edges, indirect calls and frames of one ELF."""

    def __init__(self, elf, mcpu, demangle):
        self.elf = elf
        args = [tool("llvm-objdump"), "-d", "--no-show-raw-insn", f"--mcpu={mcpu}"]
        text = run(*args, *(["--demangle"] if demangle else []), elf)
        self.starts, self.names = [], []
        self.targets, self.indirect, self.pushed, self.dynamic = {}, {}, {}, {}
        self.taken, self.movw_pairs = None, []
        # Function sizes from the symbol table: lld fills the gaps between functions with
        # 0xd4d4, which decodes as `bmi` and would read as a branch of the function before.
        sizes = {}
        for line in run(tool("llvm-nm"), "-S", "--defined-only", "-p", elf).splitlines():
            p = line.split()
            if len(p) >= 4 and p[2] in "tT":
                sizes[int(p[0], 16) & ~1] = max(sizes.get(int(p[0], 16) & ~1, 0), int(p[1], 16))
        cur, end, in_data, pending_movw = None, None, False, {}
        for line in text.splitlines():
            m = HEAD.match(line)
            if m:
                label = m.group(2)
                if label.startswith("$"):
                    in_data = label.startswith("$d")
                    continue
                cur, in_data = label, False
                start = int(m.group(1), 16)
                end = start + sizes[start] if sizes.get(start) else None
                self.starts.append(start)
                self.names.append(cur)
                for table in (self.targets, self.indirect, self.pushed, self.dynamic):
                    table.setdefault(cur, set() if table is self.targets else 0)
                continue
            m = INSN.match(line)
            if not m or cur is None:
                continue
            op, args_ = m.group(2), m.group(3)
            if end is not None and int(m.group(1), 16) >= end:
                continue  # padding after the function
            if op == "<unknown>":
                die(f"llvm-objdump cannot decode {m.group(1)} in {cur} "
                    f"(is --mcpu={mcpu} the ELF's CPU?)")
            if in_data or op.startswith("."):
                continue
            self.scan_insn(cur, int(m.group(1), 16), op, args_, pending_movw)

    def sections(self):
        """{name: (address, file offset, size)} of the ELF's sections."""
        out = {}
        for line in run(tool("llvm-readelf"), "-S", "--wide", self.elf).splitlines():
            m = re.match(r"\s*\[\s*\d+\]\s+(\S+)\s+\S+\s+([0-9a-f]+) ([0-9a-f]+) ([0-9a-f]+)", line)
            if m:
                out[m.group(1)] = tuple(int(x, 16) for x in m.group(2, 3, 4))
        return out

    def words(self, section, addresses=None):
        """The little-endian words of `section` (at `addresses` inside it, else all of them)."""
        addr, off, size = self.sections()[section]
        with open(self.elf, "rb") as fh:
            fh.seek(off)
            data = fh.read(size)
        at = range(addr, addr + size - 3, 4) if addresses is None else addresses
        return [int.from_bytes(data[a - addr:a - addr + 4], "little") for a in at
                if addr <= a <= addr + size - 4]

    def scan_insn(self, cur, addr, op, args, pending_movw):
        if BRANCH.match(op):
            t = re.search(r"0x([0-9a-f]+)", args)
            if t:
                self.targets[cur].add(int(t.group(1), 16))
            elif op in ("blx", "bx") and re.match(r"(r\d+|ip)\b", args):
                self.indirect[cur] += 1
        elif op in ("blx", "bx") and not args.startswith("lr"):
            self.indirect[cur] += 1
        base = op.split(".")[0]
        if base[-2:] in CONDITIONS and base[:-2] in ("add", "addw", "sub", "subw", "mov"):
            base = base[:-2]
        if base in ("push", "stmdb") and (base == "push" or args.startswith("sp!")):
            self.pushed[cur] += regs(args.split(",", 1)[1] if base == "stmdb" else args)
        elif base == "vpush":
            self.pushed[cur] += regs(args)
        elif base in ("sub", "subw") and re.match(r"sp,", args):
            imm = re.search(r"#(\d+)\s*$", args)
            if imm:
                self.pushed[cur] += int(imm.group(1))
            else:
                self.dynamic[cur] += 1
        elif base in ("str", "strd", "stm") and re.search(r"\[sp, #-(\d+)\]!", args):
            self.pushed[cur] += int(re.search(r"\[sp, #-(\d+)\]!", args).group(1))
        elif base == "mov" and re.match(r"sp, r", args):
            pass  # a frame-pointer restore in an epilogue
        elif re.match(r"sp,", args) and base not in ("add", "addw", "cmp", "pop", "ldr", "stm"):
            self.dynamic[cur] += 1
        mw = re.match(r"(r\d+), #(\d+)$", args)
        if base == "movw" and mw:
            pending_movw[mw.group(1)] = (addr, int(mw.group(2)))
        elif base == "movt" and mw and mw.group(1) in pending_movw:
            at, low = pending_movw.pop(mw.group(1))
            self.movw_pairs.append((at, (int(mw.group(2)) << 16) | low))

    def read_relocated_words(self):
        """The addresses the image holds as addresses: the words and movw/movt pairs the linker
        relocated (`--emit-relocs` keeps its records) in the code, the read-only data and the
        data. A plain number that happens to equal a function's address (a word of the weights)
        is not one."""
        if not any(n.startswith(".rel.") for n in self.sections()):
            die(f"{self.elf} has no relocation records (link with --emit-relocs)")
        abs32, movw = {}, set()
        current = None
        for line in run(tool("llvm-readelf"), "-r", "--wide", self.elf).splitlines():
            m = re.match(r"Relocation section '\.rel(\.\S+)'", line)
            if m:
                current = m.group(1) if m.group(1) in (".text", ".rodata", ".data") else None
                continue
            m = re.match(r"([0-9a-f]{8})\s+[0-9a-f]+\s+(R_ARM_\S+)", line)
            if not m or current is None:
                continue
            at = int(m.group(1), 16)
            if m.group(2) == "R_ARM_ABS32":
                abs32.setdefault(current, []).append(at)
            elif m.group(2) == "R_ARM_THM_MOVW_ABS_NC":
                movw.add(at)
        words = {w for sec, ats in abs32.items() for w in self.words(sec, ats)}
        self.taken = words | {value for at, value in self.movw_pairs if at in movw}

    def owner(self, addr):
        i = bisect.bisect_right(self.starts, addr) - 1
        return self.names[i] if i >= 0 else None

    def graph(self):
        return {f: {self.owner(a) for a in ts} - {f, None} for f, ts in self.targets.items()}

    def address_taken(self):
        """The functions an indirect call may reach."""
        if self.taken is None:
            self.read_relocated_words()
        starts = dict(zip(self.starts, self.names))
        return {starts[w & ~1] for w in self.taken if w & 1 and (w & ~1) in starts}

    def vectors(self):
        """The handlers of the vector table (its first word is the initial stack pointer)."""
        words = self.words(".vector_table")[1:]
        reset = self.owner(words[0] & ~1)
        others = sorted({self.owner(w & ~1) for w in words[1:] if w} - {reset, None})
        return reset, others


def reach(args):
    img = Image(args.elf, args.mcpu, demangle=True)
    graph = img.graph()
    root = args.root
    if root not in graph:
        print(f"root {root} not found")
        return 2
    seen, stack = {root}, [root]
    while stack:
        for g in graph.get(stack.pop(), ()):
            if g not in seen:
                seen.add(g)
                stack.append(g)
    # A name ends the function's, or is followed by its generic arguments: `Policy>::step` is
    # not `Policy>::step_observed`.
    missing = [r for r in args.require
               if not any(f == r or f.endswith(r) or f"{r}::<" in f for f in seen)]
    if missing:
        print(f"{root} reaches no function named like {', '.join(missing)}: the walk cannot "
              f"see the code it is meant to check")
        return 2
    bad = sorted(f for f in seen if PANIC.search(f))
    ind = sorted(f for f in seen if img.indirect.get(f))
    print(f"{len(seen)} functions reachable from {root}; panic entry points among them: "
          f"{len(bad)}; with indirect calls: {len(ind)}")
    for b in bad:
        for f in sorted(seen):
            if b in graph.get(f, ()) and not PANIC.search(f):
                print(f"edge {f} -> {b}")
    for f in ind:
        print(f"indirect {f}")
    return 1 if bad or ind else 0


def stack_sizes(elf):
    out = run(tool("llvm-readelf"), "--stack-sizes", elf)
    sizes = {}
    for line in out.splitlines():
        m = re.match(r"\s*(\d+)\s+(\S+)\s*$", line)
        if m:
            sizes[m.group(2)] = max(sizes.get(m.group(2), 0), int(m.group(1)))
    return sizes


def indirect_targets(path, img, show, graph, cuts):
    """The map file's `CALLER => TARGET` lines as {caller: {targets}}, and what is wrong with it;
    its `cut CALLER => CALLEE` lines remove a direct edge from `graph` (one that cannot run, each
    with its reason beside it) and are appended to `cuts`. The rules: a side is a demangled
    name or a part of one; a target (and both sides of a cut) must name exactly one function, a
    caller at least one (inlining moves call sites between functions); every function
    with an indirect call needs a line, every target must be address-taken, and every
    address-taken function must be some line's target (a new function pointer fails the check
    until someone reads where it is called)."""
    by_name = {show(f): f for f in img.names}
    problems, targets = [], {}

    def matching(part, lineno, many):
        if part in by_name:
            return [by_name[part]]
        hits = [f for name, f in by_name.items() if part in name]
        if not hits or (len(hits) > 1 and not many):
            problems.append(f"{path}:{lineno}: `{part}` names {len(hits)} functions, not one")
            return []
        return hits

    with open(path) as fh:
        for lineno, line in enumerate(fh, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            if "=>" not in line:
                problems.append(f"{path}:{lineno}: not `CALLER => TARGET`")
                continue
            cut = line.startswith("cut ")
            left, right = (x.strip() for x in line.removeprefix("cut ").split("=>", 1))
            callers = matching(left, lineno, many=not cut)
            target = next(iter(matching(right, lineno, many=False)), None)
            for caller in callers if target else ():
                if cut:
                    if target not in graph.get(caller, ()):
                        problems.append(f"{path}:{lineno}: cuts an edge the image does not have")
                    graph[caller] = graph[caller] - {target}
                    cuts.append((caller, target))
                else:
                    targets.setdefault(caller, set()).add(target)
    taken = img.address_taken()
    for f, n in img.indirect.items():
        if n and f not in targets:
            problems.append(f"{show(f)} makes {n} indirect calls and {path} does not say to what")
    for f in sorted({t for ts in targets.values() for t in ts} - taken):
        problems.append(f"{path} names {show(f)} as a target, but its address is not taken")
    for f in sorted(taken - {t for ts in targets.values() for t in ts}):
        problems.append(f"the address of {show(f)} is taken and {path} names no caller of it")
    return targets, problems


def stack(args):
    img = Image(args.elf, args.mcpu, demangle=False)
    llvm = stack_sizes(args.elf)
    if not llvm:
        print(f"callgraph: {args.elf} has no .stack_sizes section (build with "
              "-Z emit-stack-sizes)")
        return 1
    mangled = run(tool("llvm-nm"), "--defined-only", "-p", args.elf).splitlines()
    plain = run(tool("llvm-nm"), "--defined-only", "-p", "-C", args.elf).splitlines()
    pretty = {a.split(" ", 2)[-1]: b.split(" ", 2)[-1] for a, b in zip(mangled, plain)}
    show = lambda f: pretty.get(f, f)  # noqa: E731

    frame, disagree, only_asm, unsized = {}, [], [], []
    for f in img.names:
        asm = img.pushed[f]
        if img.dynamic[f]:
            unsized.append(f)
        if f in llvm:
            if asm != llvm[f]:
                disagree.append((f, llvm[f], asm))
            frame[f] = max(asm, llvm[f])
        else:
            only_asm.append(f)
            frame[f] = asm
    graph = img.graph()
    ok = True
    cuts = []
    indirect, problems = indirect_targets(args.indirect, img, show, graph, cuts)
    for p in problems:
        print(f"stack: FAIL: {p}")
        ok = False
    for f, n in img.indirect.items():
        if n:
            graph[f] = graph[f] | indirect.get(f, set())

    depth, via, onpath, cycles = {}, {}, set(), []

    def deepest(f):
        if f in depth:
            return depth[f]
        if f in onpath:
            cycles.append(f)
            return 0
        onpath.add(f)
        best, arg = 0, None
        for g in graph.get(f, ()):
            d = deepest(g)
            if d > best:
                best, arg = d, g
        onpath.discard(f)
        depth[f], via[f] = frame[f] + best, arg
        return depth[f]

    sys.setrecursionlimit(100000)
    reset, handlers = img.vectors()
    total = deepest(reset)
    print(f"stack: {len(img.names)} functions, {len(llvm)} sized by LLVM; "
          f"{len(img.address_taken())} address-taken, {sum(1 for n in img.indirect.values() if n)}"
          f" with indirect calls ({args.indirect})")
    print(f"stack: {show(reset)} (reset): {total} B, deepest chain:")
    f = reset
    while f:
        print(f"stack:     {frame[f]:6d} B  {show(f)[:110]}")
        f = via[f]
    for h in handlers:
        d = deepest(h)
        total += d + EXCEPTION_FRAME
        print(f"stack: {show(h)[:60]}: {d} B + {EXCEPTION_FRAME} B exception frame")
    print(f"stack: {len(llvm) - len(disagree)} of {len(llvm)} LLVM frame sizes equal the "
          "disassembly's decrements")
    if disagree:
        print(f"stack: {len(disagree)} functions whose disassembled decrements differ from "
              "LLVM's size (the larger used):")
        for f, a, b in disagree:
            print(f"stack:     LLVM {a} B, disassembly {b} B: {show(f)[:100]}")
    if only_asm:
        print("stack: sized from the disassembly only: "
              + ", ".join(f"{show(f)} {frame[f]} B" for f in only_asm))
    reached = set(depth)
    if unsized and reached & set(unsized):
        print("stack: FAIL: sp moved by a register in " + ", ".join(show(f) for f in unsized))
        ok = False
    if cycles:
        print("stack: FAIL: recursion through " + ", ".join(sorted({show(c) for c in cycles})))
        ok = False
    for want in args.require:
        if not any(want in show(f) for f in reached):
            print(f"stack: FAIL: {want} is not reached from the vector table: the walk misses "
                  "calls")
            ok = False
    for f, g in cuts:
        print(f"stack: edge cut ({args.indirect}): {show(f)[:80]} -> {show(g)[:80]}")
    print(f"stack: bound {total} B (reset + every handler nested once)")
    if args.limit is not None and total > args.limit:
        print(f"stack: FAIL: over the {args.limit} B the stack has")
        ok = False
    return 0 if ok else 1


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reach")
    r.add_argument("elf")
    r.add_argument("root")
    r.add_argument("--mcpu", default="cortex-m4")
    r.add_argument("--require", action="append", default=[],
                   help="a function (part of its name) the walk must reach")
    s = sub.add_parser("stack")
    s.add_argument("elf")
    s.add_argument("--mcpu", default="cortex-m7")
    s.add_argument("--limit", type=int)
    s.add_argument("--require", action="append", default=[])
    s.add_argument("--indirect", required=True,
                   help="the targets of each indirect call: `CALLER => TARGET` lines")
    args = p.parse_args()
    return reach(args) if args.cmd == "reach" else stack(args)


if __name__ == "__main__":
    sys.exit(main())
