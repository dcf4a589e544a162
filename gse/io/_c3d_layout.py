"""Structural check of a C3D file before ezc3d parses it.

ezc3d crashes the process (segmentation fault) on some truncated or corrupt files and silently
reads fewer frames from a file cut inside its data section. This walks the header and the
parameter section with bounds checks and compares the data section with the frame count the
header states, so a bad upload becomes a :class:`GaitDataError` instead.
"""

from __future__ import annotations

import struct

from gse.errors import GaitDataError

_PROCESSORS = {84: "<", 85: "<", 86: ">"}  # Intel, DEC (little-endian words), MIPS


def _float(raw: bytes, order: str, processor: int) -> float:
    if processor == 85:  # DEC VAX F-float: swap the 16-bit halves, read as IEEE, divide by 4
        return struct.unpack("<f", raw[2:4] + raw[0:2])[0] / 4.0
    return struct.unpack(order + "f", raw)[0]


def check_c3d_layout(raw: bytes, source: str) -> dict:
    """Raise :class:`GaitDataError` for a file ezc3d must not be given; else ``{"processor",
    "notes"}`` (what the header and the parameters disagree on, and which was trusted)."""
    if len(raw) < 512:
        raise GaitDataError(f"only {len(raw)} bytes; a C3D file has at least a 512-byte header", source)
    if raw[1] != 0x50:
        raise GaitDataError("not a C3D file (byte 2 is not the 0x50 signature)", source)
    param_start = (raw[0] - 1) * 512
    if raw[0] < 2 or param_start + 4 > len(raw):
        raise GaitDataError("the header points to a parameter section outside the file (truncated?)", source)
    n_blocks, processor = raw[param_start + 2], raw[param_start + 3]
    if processor not in _PROCESSORS:
        raise GaitDataError(f"unknown processor type {processor} in the parameter section (corrupt file?)",
                            source)
    order = _PROCESSORS[processor]
    notes: list[str] = []
    end = param_start + 512 * n_blocks
    if n_blocks == 0 or end > len(raw):
        raise GaitDataError(f"the parameter section should span {n_blocks} blocks but the file ends first "
                            "(truncated?)", source)
    w = struct.unpack(order + "12H", raw[:24])
    n_points, analog_per_frame, first, last, data_start = w[1], w[2], w[3], w[4], w[8]
    if data_start >= 2 and (data_start - 1) * 512 > end:
        # several writers state too few parameter blocks; the section runs up to the data
        end = min(len(raw), (data_start - 1) * 512)
    _walk_parameters(raw, param_start + 4, end, order, source)
    is_float = _float(raw[12:16], order, processor) < 0
    if last < first:
        raise GaitDataError(f"the header's last frame {last} is before its first frame {first}", source)
    n_frames = last - first + 1
    word = 4 if is_float else 2
    per_frame = (4 * n_points + analog_per_frame) * word
    data_offset = (data_start - 1) * 512
    if data_start < 2 or data_offset > len(raw):
        raise GaitDataError("the header points to a data section outside the file (truncated?)", source)
    if per_frame and len(raw) - data_offset < n_frames * per_frame:
        held = (len(raw) - data_offset) // per_frame
        stated = _point_frames(raw, param_start, end, processor)
        whole = (len(raw) - data_offset) % per_frame == 0
        if stated is not None and 1 <= stated <= held:
            notes.append(f"header and parameters disagree: the header states {n_frames} frames, POINT:FRAMES "
                         f"{stated} (what the data section holds); the parameters are trusted")
        elif whole and held >= 2:
            # a writer that stopped after a whole frame and never updated the header (e.g. Optotrak)
            notes.append(f"the header states {n_frames} frames but the data section holds {held} whole frames "
                         "and ends exactly after the last one; those frames are read")
        else:
            raise GaitDataError(f"the header states {n_frames} frames but the data section holds only {held} "
                                "(truncated file)", source)
    return {"processor": processor, "notes": notes}


def _point_frames(raw: bytes, param_start: int, end: int, processor: int) -> int | None:
    from ._c3d_raw import _parameters, _Reader

    try:
        params = _parameters(_Reader(raw[:end], processor), param_start + 4, end, "")
        value = params["POINT"]["FRAMES"]["value"]
        return int(value[0]) if len(value) else None
    except (KeyError, GaitDataError, IndexError, ValueError, struct.error):
        return None


def _walk_parameters(raw: bytes, pos: int, end: int, order: str, source: str) -> None:
    corrupt = "the parameter section is corrupt"
    seen = 0
    while True:
        if pos + 2 > end:
            raise GaitDataError(f"{corrupt} (a parameter runs past its end)", source)
        name_len = abs(struct.unpack("b", raw[pos:pos + 1])[0])
        group_id = struct.unpack("b", raw[pos + 1:pos + 2])[0]
        if name_len == 0:
            return
        p = pos + 2 + name_len
        if p + 2 > end:
            raise GaitDataError(f"{corrupt} (a name runs past its end)", source)
        offset = struct.unpack(order + "h", raw[p:p + 2])[0]
        if group_id > 0:
            if p + 4 > end:
                raise GaitDataError(f"{corrupt} (a parameter header runs past its end)", source)
            kind = struct.unpack("b", raw[p + 2:p + 3])[0]
            ndim = raw[p + 3]
            if kind not in (-1, 1, 2, 4) or p + 4 + ndim > end:
                raise GaitDataError(f"{corrupt} (bad parameter type {kind})", source)
            size = abs(kind)
            for d in raw[p + 4:p + 4 + ndim]:
                size *= d
            q = p + 4 + ndim + size
            if q + 1 > end or q + 1 + raw[q] > end:
                raise GaitDataError(f"{corrupt} (parameter data run past its end)", source)
        seen += 1
        if offset == 0:
            return
        nxt = p + offset
        if offset < 0:  # ezc3d spends most of a minute on such a file before it gives up
            raise GaitDataError(f"{corrupt} (a link points backwards)", source)
        if nxt <= pos or nxt > end:
            raise GaitDataError(f"{corrupt} (a link points outside it)", source)
        pos = nxt
        if seen > 100000:
            raise GaitDataError(f"{corrupt} (too many records)", source)
