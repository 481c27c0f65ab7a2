#!/usr/bin/env python3
"""Writes fuzz seeds: small valid weights blobs (blob v1) and manifests, the shipped manifests,
CAN frames and candump text from the HAL's recorded session, and TOML configs from the kept
training runs.

An independent implementation of the format documented in core/src/weights/mod.rs, using zlib's
CRC-32. Usage (from core/): python3 fuzz/make_seeds.py
"""
import json
import os
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
DTYPES = {"f32": (1, "f"), "i8": (2, "b"), "i16": (3, "h"), "i32": (4, "i")}


def blob(arch_id, tensors):
    """tensors: [(name, dtype, shape, values)] -> bytes."""
    n = len(tensors)
    data_offset = 32 + 64 * n
    table, data = b"", b""
    for name, dtype, shape, values in tensors:
        code, fmt = DTYPES[dtype]
        payload = struct.pack("<%d%s" % (len(values), fmt), *values)
        offset = data_offset + len(data)
        dims = list(shape) + [0] * (4 - len(shape))
        table += struct.pack("<36sBBxx4III", name.encode(), code, len(shape), *dims, offset, len(payload))
        data += payload + b"\0" * (-len(payload) % 16)
    total = data_offset + len(data)
    head = struct.pack("<4sHHIIIIII", b"RMMW", 1, 32, arch_id, n, 32, data_offset, total, 0)
    body = head + table + data
    crc = zlib.crc32(body[:28] + body[32:]) & 0xFFFFFFFF
    return body[:28] + struct.pack("<I", crc) + body[32:]


def manifest(arch, arch_id, b, distortion="wang", lo=-1.0, hi=1.0):
    crc = struct.unpack_from("<I", b, 28)[0]
    return json.dumps({
        "format": 1, "arch": arch, "arch_id": arch_id,
        "blob": {"len": len(b), "crc32": crc}, "dtype": "f32",
        "risk": {"distortion": distortion, "beta_min": lo, "beta_max": hi},
        "normaliser": {"eps": 0.01, "samples": 12345},
        "provenance": {"trained": False, "source": "make_seeds.py", "run": "seed",
                       "commit": "0000000", "config": "none"},
    }, separators=(",", ":")).encode()


def main():
    blobs = {
        "empty": blob(7, []),
        "one": blob(0x1234, [("w", "f32", [2, 3], [0.0, 1.0, 2.0, 3.0, 4.0, 5.0])]),
        "mixed": blob(0xABCD0123, [
            ("encoder.fc.weight", "f32", [2, 2], [1.5, -2.0, 0.25, 8.0]),
            ("encoder.fc.bias", "f32", [2], [0.5, -0.5]),
            ("q", "i8", [3], [1, -1, -128]),
            ("s", "i16", [1, 2], [-2, 300]),
            ("l", "i32", [1, 1, 1, 1], [-70000]),
        ]),
    }
    for target in ("blob", "manifest"):
        os.makedirs(os.path.join(HERE, "corpus", target), exist_ok=True)
    for name, b in blobs.items():
        with open(os.path.join(HERE, "corpus", "blob", name + ".rmw"), "wb") as f:
            f.write(b)
    for name, m in {
        "wang": manifest("nav-teacher-cpu", 1, blobs["mixed"]),
        "cvar": manifest("pick-student-cpu", 4294967295, blobs["one"], "cvar", 0.1, 1.0),
    }.items():
        with open(os.path.join(HERE, "corpus", "manifest", name + ".json"), "wb") as f:
            f.write(m)
        with open(os.path.join(HERE, "corpus", "blob", "manifest-" + name + ".json"), "wb") as f:
            f.write(m)
    # CAN: the recorded session's frames as 14-byte records (flags, id, dlc, data) and the
    # session log itself as candump text.
    os.makedirs(os.path.join(HERE, "corpus", "can"), exist_ok=True)
    log_path = os.path.join(HERE, "..", "..", "hal", "tests", "data", "session.log")
    with open(log_path, "rb") as f:
        log = f.read()
    records = b""
    for line in log.decode().splitlines()[:200]:
        parts = line.split()
        if len(parts) < 3 or "#" not in parts[2]:
            continue
        ident, data = parts[2].split("#", 1)
        if data.startswith("R") or not all(c in "0123456789abcdefABCDEF" for c in data):
            continue
        payload = bytes.fromhex(data)
        extended = len(ident) > 3
        records += struct.pack("<BIB", 1 if extended else 0, int(ident, 16), len(payload))
        records += payload + b"\0" * (8 - len(payload))
    with open(os.path.join(HERE, "corpus", "can", "session-frames.bin"), "wb") as f:
        f.write(records)
    with open(os.path.join(HERE, "corpus", "can", "session.log"), "wb") as f:
        f.write(log[:4096])
    # Manifests with every section: the shipped ones (evaluation, quantisation, camera).
    blobs_dir = os.path.join(ROOT, "weights", "blobs")
    for name in ("nav-student-cpu.json", "nav-student-cpu-int8.json", "nav-student-cpu-xtion.json",
                 "pick-teacher-cpu-wang.json"):
        with open(os.path.join(blobs_dir, name), "rb") as f:
            text = f.read()
        with open(os.path.join(HERE, "corpus", "manifest", "shipped-" + name), "wb") as f:
            f.write(text)
    # Configs: the saved training configs of the kept runs (every table of the training, the
    # navigation and the pick configs), each task's part as a task config of its own, and the
    # small overlays of the documentation's form.
    os.makedirs(os.path.join(HERE, "corpus", "config"), exist_ok=True)
    runs = os.path.join(ROOT, "weights", "runs")
    saved = sorted(d for d in os.listdir(runs) if os.path.exists(os.path.join(runs, d, "config.toml")))
    for d in saved[:1]:
        with open(os.path.join(runs, d, "config.toml")) as f:
            text = f.read()
        write_config("train-" + d, text)
        for task in ("nav", "pick"):
            write_config(task + "-" + d, task_part(text, task))
    write_config("overlay-threads", "threads = 1\n[pick]\nobj_goal_requires_grasp = true\n")
    write_config("overlay-nav", "[nav]\nepisode_steps = 300\n")
    print("seeds written to", os.path.join(HERE, "corpus"))


def write_config(name, text):
    with open(os.path.join(HERE, "corpus", "config", name + ".toml"), "w") as f:
        f.write(text)


def task_part(text, task):
    """The tables `[task]` and `[task.*]` of a saved training config as a document of their own
    (`[task.reward]` becomes `[reward]`, the keys under `[task]` top-level)."""
    out, keep = [], False
    for line in text.splitlines():
        head = line.strip()
        if head.startswith("["):
            name = head.strip("[]")
            keep = name == task or name.startswith(task + ".")
            if not keep or name == task:
                continue
            line = line.replace(task + ".", "", 1)
        if keep:
            out.append(line)
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    main()
