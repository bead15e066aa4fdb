#!/usr/bin/env python3
"""Reference decoder/encoder of the sea-ice coupling wire format, written from
docs/wire-format.md alone (standard library only; numpy optional for speed).

    python3 seaice_wire.py decode FILE      # print a decoded message as JSON (data summarised)
    python3 seaice_wire.py example          # print the hex of the worked example of the docs
    python3 seaice_wire.py encode-example FILE   # write the worked example's bytes to FILE

The Rust test `interfaces/tests/wire_format.rs` runs this script on messages produced by the
Rust encoder and compares both ways, so the document, this script and the Rust code agree.
"""
import json
import struct
import sys

MAGIC = b"SICE"
SCHEMA_VERSION = 1
BODY_KINDS = ["Handshake", "OceanToIce", "AtmosphereToIce", "IceToOcean", "IceToAtmosphere", "Control"]
DIRECTIONS = ["OceanToIce", "AtmosphereToIce", "IceToOcean", "IceToAtmosphere"]
GRID_KINDS = ["LonLat", "Cartesian"]
CONTROL_KINDS = ["StepDone", "Finish", "Abort"]
LONLAT_KEYS = ["lon0_deg", "lat0_deg", "dlon_deg", "dlat_deg"]
CARTESIAN_KEYS = ["origin_lon_deg", "origin_lat_deg", "x0_m", "y0_m", "dx_m", "dy_m"]


def fnv1a64(data):
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


class Reader:
    def __init__(self, buf):
        self.buf = memoryview(buf)
        self.pos = 0

    def take(self, n):
        if n < 0 or self.pos + n > len(self.buf):
            raise ValueError(f"truncated: need {n} bytes at offset {self.pos}, have {len(self.buf) - self.pos}")
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u8(self):
        return self.take(1)[0]

    def u32(self):
        return struct.unpack("<I", self.take(4))[0]

    def u64(self):
        return struct.unpack("<Q", self.take(8))[0]

    def f64(self):
        return struct.unpack("<d", self.take(8))[0]

    def string(self):
        n = self.u64()
        return bytes(self.take(n)).decode("utf-8")

    def f64_array(self):
        n = self.u64()  # byte length
        if n % 8:
            raise ValueError("field data length is not a multiple of 8")
        raw = self.take(n)
        try:
            import numpy as np
            return np.frombuffer(raw, "<f8").copy()
        except ImportError:
            return list(struct.unpack(f"<{n // 8}d", raw))


def read_grid(r):
    kind = r.u32()
    if kind == 0:
        g = {k: r.f64() for k in LONLAT_KEYS}
    elif kind == 1:
        g = {k: r.f64() for k in CARTESIAN_KEYS}
    else:
        raise ValueError(f"unknown grid kind {kind}")
    g["nx"] = r.u32()
    g["ny"] = r.u32()
    g["kind"] = GRID_KINDS[kind]
    return g


def read_specs(r):
    out = []
    for _ in range(r.u64()):
        d = r.u32()
        out.append({"direction": DIRECTIONS[d], "name": r.string(), "unit": r.string()})
    return out


def decode(buf):
    r = Reader(buf)
    magic = bytes(r.take(4))
    if magic != MAGIC:
        raise ValueError(f"bad magic {magic!r}")
    version = r.u32()
    if version != SCHEMA_VERSION:
        raise ValueError(f"unsupported schema version {version}")
    header = {
        "schema_version": version,
        "run": r.string(),
        "producer": r.string(),
        "step": r.u64(),
        "model_time_s": r.f64(),
        "grid_id": r.u64(),
    }
    kind = r.u32()
    if kind >= len(BODY_KINDS):
        raise ValueError(f"unknown body kind {kind}")
    name = BODY_KINDS[kind]
    if name == "Handshake":
        body = {"provides": read_specs(r), "needs": read_specs(r)}
        body["grid"] = read_grid(r) if r.u8() == 1 else None
        body["coupling_interval_s"] = r.f64()
        body["start_time_s"] = r.f64()
        body["end_time_s"] = r.f64()
    elif name == "Control":
        c = r.u32()
        body = {"control": CONTROL_KINDS[c]}
        if CONTROL_KINDS[c] == "Abort":
            body["reason"] = r.string()
    else:
        grid = read_grid(r)
        fields = []
        for _ in range(r.u64()):
            fields.append({"name": r.string(), "unit": r.string(), "data": r.f64_array()})
        body = {"grid": grid, "fields": fields}
    if r.pos != len(r.buf):
        raise ValueError(f"{len(r.buf) - r.pos} trailing bytes")
    return {"header": header, "kind": name, "body": body}


def w_string(s):
    b = s.encode("utf-8")
    return struct.pack("<Q", len(b)) + b


def w_grid(g):
    kind = GRID_KINDS.index(g["kind"])
    keys = LONLAT_KEYS if kind == 0 else CARTESIAN_KEYS
    return struct.pack("<I", kind) + b"".join(struct.pack("<d", g[k]) for k in keys) + struct.pack("<II", g["nx"], g["ny"])


def w_f64_array(data):
    """u64 byte length, then the values as little-endian f64 (numpy arrays without a loop)."""
    if hasattr(data, "astype"):
        raw = data.astype("<f8", copy=False).tobytes()
    else:
        data = list(data)
        raw = struct.pack(f"<{len(data)}d", *data)
    return struct.pack("<Q", len(raw)) + raw


def grid_id(g):
    """The header's grid_id of a body with grid `g` (None: 0)."""
    return fnv1a64(w_grid(g)) if g else 0


def encode(msg):
    """Encodes a message given as the dict `decode` returns (grid_id is recomputed)."""
    h, kind, body = msg["header"], msg["kind"], msg["body"]
    grid = body.get("grid") if kind != "Control" else None
    gid = grid_id(grid)
    out = MAGIC + struct.pack("<I", SCHEMA_VERSION) + w_string(h["run"]) + w_string(h["producer"])
    out += struct.pack("<QdQ", h["step"], h["model_time_s"], gid)
    out += struct.pack("<I", BODY_KINDS.index(kind))
    if kind == "Handshake":
        for lst in (body["provides"], body["needs"]):
            out += struct.pack("<Q", len(lst))
            for s in lst:
                out += struct.pack("<I", DIRECTIONS.index(s["direction"])) + w_string(s["name"]) + w_string(s["unit"])
        out += (b"\x01" + w_grid(grid)) if grid else b"\x00"
        out += struct.pack("<ddd", body["coupling_interval_s"], body["start_time_s"], body["end_time_s"])
    elif kind == "Control":
        c = CONTROL_KINDS.index(body["control"])
        out += struct.pack("<I", c)
        if body["control"] == "Abort":
            out += w_string(body["reason"])
    else:
        out += w_grid(grid) + struct.pack("<Q", len(body["fields"]))
        for f in body["fields"]:
            out += w_string(f["name"]) + w_string(f["unit"]) + w_f64_array(f["data"])
    return out


def example():
    """The worked example of docs/wire-format.md: a 2x1 Cartesian ocean field set, one field."""
    return {
        "header": {"run": "r1", "producer": "ocean", "step": 3, "model_time_s": 948685200.0},
        "kind": "OceanToIce",
        "body": {
            "grid": {"kind": "Cartesian", "origin_lon_deg": 121.35, "origin_lat_deg": 40.5,
                     "x0_m": 0.0, "y0_m": 0.0, "dx_m": 1000.0, "dy_m": 1000.0, "nx": 2, "ny": 1},
            "fields": [{"name": "ssh", "unit": "m", "data": [0.25, -1.5]}],
        },
    }


def summary(msg):
    def conv(v):
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, list):
            return [conv(x) for x in v]
        if hasattr(v, "tolist"):
            v = v.tolist()
        return v
    out = conv(msg)
    for f in out["body"].get("fields", []) if isinstance(out["body"], dict) else []:
        d = f["data"]
        f["data"] = {"len": len(d), "first": d[:3]}
    return out


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "example":
        print(encode(example()).hex())
    elif len(sys.argv) == 3 and sys.argv[1] == "encode-example":
        open(sys.argv[2], "wb").write(encode(example()))
    elif len(sys.argv) == 3 and sys.argv[1] == "decode":
        print(json.dumps(summary(decode(open(sys.argv[2], "rb").read()))))
    else:
        print(__doc__)
        sys.exit(2)
