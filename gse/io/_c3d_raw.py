"""A small C3D parser in numpy, for the files ezc3d does not read (big-endian SGI/MIPS processor).

It returns the same nested structure as ``ezc3d.c3d`` (``header``, ``parameters`` with ``value``,
``data.points`` (4, n, frames) and ``data.analogs`` (1, n, samples)) so :func:`read_c3d` treats
both alike. Layout from the C3D format description (c3d.org, "The C3D File Format User Guide"):
a 512-byte header, a parameter section whose fourth byte names the processor (84 Intel,
85 DEC, 86 MIPS/SGI), then frames of points (X, Y, Z, residual word) followed by analog samples.
DEC floats are VAX F-floats (IEEE single with the 16-bit halves swapped, exponent bias 2 higher).
"""

from __future__ import annotations

import struct

import numpy as np

from gse.errors import GaitDataError

PROCESSORS = {84: "Intel", 85: "DEC (VAX)", 86: "SGI/MIPS (big-endian)"}


def _dec_to_ieee(words: np.ndarray) -> np.ndarray:
    """VAX F-float bytes (as little-endian uint32 with halves swapped) to float32 values."""
    u = words.astype(np.uint32)
    swapped = ((u & 0xFFFF) << 16) | (u >> 16)
    return (swapped.view(np.float32) / 4.0).astype(np.float32)


class _Reader:
    def __init__(self, raw: bytes, processor: int):
        self.raw = raw
        self.processor = processor
        self.order = ">" if processor == 86 else "<"

    def i16(self, pos: int) -> int:
        return struct.unpack(self.order + "h", self.raw[pos:pos + 2])[0]

    def u16(self, pos: int) -> int:
        return struct.unpack(self.order + "H", self.raw[pos:pos + 2])[0]

    def f32(self, pos: int) -> float:
        return float(self.floats(self.raw[pos:pos + 4])[0])

    def floats(self, buf: bytes) -> np.ndarray:
        if self.processor == 85:
            return _dec_to_ieee(np.frombuffer(buf, dtype="<u4"))
        return np.frombuffer(buf, dtype=self.order + "f4")


def parse(raw: bytes, source: str) -> dict:
    param_start = (raw[0] - 1) * 512
    processor = raw[param_start + 3]
    r = _Reader(raw, processor)
    w = [r.u16(2 * i) for i in range(12)]
    n_points, analog_per_frame, first, last = w[1], w[2], w[3], w[4]
    scale = r.f32(12)
    data_start = w[8]
    header_rate = r.f32(20)
    params = _parameters(r, param_start + 4, min(len(raw), max(param_start + 512 * raw[param_start + 2],
                                                              (data_start - 1) * 512)), source)

    def p(group, name, default=None):
        try:
            return params[group][name]["value"]
        except KeyError:
            return default

    n_frames = last - first + 1
    used = p("POINT", "USED")
    n_points = int(used[0]) if used is not None and len(used) else n_points
    pscale = p("POINT", "SCALE")
    scale = float(pscale[0]) if pscale is not None and len(pscale) else scale
    ds = p("POINT", "DATA_START")
    if ds is not None and len(ds) and int(ds[0]) >= 2:
        data_start = int(ds[0])
    point_rate = p("POINT", "RATE")
    point_rate = float(point_rate[0]) if point_rate is not None and len(point_rate) else header_rate
    n_analog = p("ANALOG", "USED")
    n_analog = int(n_analog[0]) if n_analog is not None and len(n_analog) else 0
    per_point_frame = analog_per_frame // n_analog if n_analog else 0
    is_float = scale < 0
    word = 4 if is_float else 2
    per_frame = (4 * n_points + n_analog * per_point_frame) * word
    offset = (data_start - 1) * 512
    have = (len(raw) - offset) // per_frame if per_frame else n_frames
    if have < n_frames:
        raise GaitDataError(f"the file states {n_frames} frames but its data section holds only {have} "
                            "(truncated file)", source)
    block = raw[offset:offset + n_frames * per_frame]
    if is_float:
        values = r.floats(block).astype(float)
    else:
        values = np.frombuffer(block, dtype=r.order + "i2").astype(float)
    values = values.reshape(n_frames, -1)
    pts = values[:, :4 * n_points].reshape(n_frames, n_points, 4)
    points = np.full((4, n_points, n_frames), np.nan)
    if n_points:
        resid = pts[:, :, 3]
        if not is_float:
            xyz = pts[:, :, :3] * abs(scale)
            resid_word = resid
        else:
            xyz = pts[:, :, :3]
            resid_word = resid
        invalid = resid_word < 0
        xyz = np.where(invalid[:, :, None], np.nan, xyz)
        points[:3] = np.transpose(xyz, (2, 1, 0))
        points[3] = 1.0
    analogs = np.zeros((1, n_analog, n_frames * per_point_frame))
    if n_analog:
        a = values[:, 4 * n_points:].reshape(n_frames, per_point_frame, n_analog)
        a = a.reshape(-1, n_analog).T
        if not is_float and str((list(p("ANALOG", "FORMAT", [])) or ["SIGNED"])[0]).strip().upper() == "UNSIGNED":
            a = np.where(a < 0, a + 65536, a)
        off = np.asarray(p("ANALOG", "OFFSET", []), dtype=float).ravel()
        sc = np.asarray(p("ANALOG", "SCALE", []), dtype=float).ravel()
        gen = p("ANALOG", "GEN_SCALE")
        gen = float(gen[0]) if gen is not None and len(gen) else 1.0
        off = np.concatenate([off[:n_analog], np.zeros(max(0, n_analog - off.size))])
        sc = np.concatenate([sc[:n_analog], np.ones(max(0, n_analog - sc.size))])
        analogs[0] = (a - off[:, None]) * sc[:, None] * gen
    analog_rate = point_rate * per_point_frame
    return {"header": {"points": {"size": n_points, "frame_rate": point_rate, "first_frame": first - 1,
                                  "last_frame": first - 2 + n_frames},
                       "analogs": {"size": n_analog, "frame_rate": analog_rate}},
            "parameters": params, "data": {"points": points, "analogs": analogs}}


def _parameters(r: _Reader, pos: int, end: int, source: str) -> dict:
    raw = r.raw
    groups: dict[int, str] = {}
    pending: list[tuple[int, str, dict]] = []
    corrupt = "the parameter section is corrupt"
    for _ in range(100000):
        if pos + 2 > end:
            break
        name_len = abs(struct.unpack("b", raw[pos:pos + 1])[0])
        gid = struct.unpack("b", raw[pos + 1:pos + 2])[0]
        if name_len == 0:
            break
        name = raw[pos + 2:pos + 2 + name_len].decode("latin-1").strip().upper()
        p = pos + 2 + name_len
        nxt = r.i16(p)
        if gid < 0:
            groups[-gid] = name
        else:
            kind = struct.unpack("b", raw[p + 2:p + 3])[0]
            ndim = raw[p + 3]
            dims = list(raw[p + 4:p + 4 + ndim])
            q = p + 4 + ndim
            size = abs(kind) * int(np.prod(dims)) if ndim else abs(kind)
            if kind not in (-1, 1, 2, 4) or q + size > len(raw):
                raise GaitDataError(f"{corrupt} (parameter {name} has type {kind} or runs past the file)", source)
            buf = raw[q:q + size]
            pending.append((gid, name, {"value": _value(r, kind, dims, buf)}))
        if nxt == 0:
            break
        if nxt < 0 or p + nxt <= pos:
            raise GaitDataError(f"{corrupt} (a link points backwards)", source)
        pos = p + nxt
    out: dict = {g: {} for g in groups.values()}
    for gid, name, val in pending:
        out.setdefault(groups.get(gid, f"GROUP{gid}"), {})[name] = val
    return out


def _value(r: _Reader, kind: int, dims: list[int], buf: bytes):
    if kind == -1:
        if not dims:
            return [buf.decode("latin-1").strip()]
        width = dims[0]
        n = int(np.prod(dims[1:])) if len(dims) > 1 else 1
        return [buf[i * width:(i + 1) * width].decode("latin-1").strip() for i in range(n)]
    if kind == 1:
        arr = np.frombuffer(buf, dtype=np.int8).astype(int)
    elif kind == 2:
        arr = np.frombuffer(buf, dtype=r.order + "i2").astype(int)
    else:
        arr = r.floats(buf).astype(float)
    if len(dims) > 1:
        return arr.reshape(dims, order="F")
    return arr
