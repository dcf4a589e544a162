"""Pelvis pose (centre and orientation) from pelvic markers.

Centre: mean of the two ASIS and two PSIS markers (with a single sacral marker standing in
for the PSIS midpoint when the PSIS are missing). Axes: y from right to left ASIS; x from the
PSIS midpoint (or sacrum) to the ASIS midpoint, made orthogonal to y; z = x × y. Angles as in
:mod:`gse.recording`: R = Rz(rotation)·Ry(tilt)·Rx(list), so positive tilt is anterior (the
ASIS lower than the PSIS, as in most people standing).
"""

from __future__ import annotations

import re

import numpy as np

from gse.errors import GaitDataError
from gse.io._opensim import orientation_angles
from gse.io._validate import MAX_GAP_S, fill_gaps
from gse.recording import Recording, Stream

# Spellings, lower case with punctuation and spaces removed (and a vendor prefix such as ``Matt:``
# dropped by the reader), that labs use for each landmark. docs/formats.md lists this table.
ALIASES: dict[str, tuple[str, ...]] = {
    "RASI": ("rasi", "rasis", "rightasis", "asisr", "rightasi", "rias", "riasis", "rantsupiliacspine"),
    "LASI": ("lasi", "lasis", "leftasis", "asisl", "leftasi", "lias", "liasis", "lantsupiliacspine"),
    "RPSI": ("rpsi", "rpsis", "rightpsis", "psisr", "rightpsi", "rips", "ripsis", "rpostsupiliacspine"),
    "LPSI": ("lpsi", "lpsis", "leftpsis", "psisl", "leftpsi", "lips", "lipsis", "lpostsupiliacspine"),
    "SACR": ("sacr", "sacrum", "sacral", "s2", "vsacral", "vsacrum", "midpsis", "vsac", "sac"),
}


def _key(label: str) -> str:
    return re.sub(r"[^a-z0-9]", "", label.lower())


def find_pelvis_markers(labels: list[str]) -> dict[str, str]:
    """Landmark (RASI, LASI, RPSI, LPSI, SACR) → the recording's label, for those present."""
    keyed = {_key(lb): lb for lb in labels}
    found = {}
    for landmark, spellings in ALIASES.items():
        for s in spellings:
            if s in keyed:
                found[landmark] = keyed[s]
                break
    return found


def pelvis_pose(recording: Recording, max_gap_s: float = MAX_GAP_S) -> tuple[Stream, Stream]:
    """``pelvis_position`` (m) and ``pelvis_orientation`` (rad) at the marker rate.

    Gaps up to ``max_gap_s`` in the markers used are filled (noted in ``recording.notes``);
    longer gaps, or missing ASIS / posterior markers, are a :class:`GaitDataError`.
    """
    markers = recording.stream("markers")
    found = find_pelvis_markers(recording.marker_labels())
    missing = [m for m in ("RASI", "LASI") if m not in found]
    if missing:
        raise GaitDataError(f"pelvis pose needs both ASIS markers; none found for {', '.join(missing)} "
                            f"(labels tried: {', '.join(a for m in missing for a in ALIASES[m])})", "markers")
    posterior = ["RPSI", "LPSI"] if "RPSI" in found and "LPSI" in found else ["SACR"] if "SACR" in found else None
    if posterior is None:
        raise GaitDataError("pelvis pose needs both PSIS markers or a sacral marker (S2, V.Sacral, SACR); "
                            "none found", "markers")
    used = ["RASI", "LASI"] + posterior
    labels = [found[m] for m in used]
    sub = Stream("markers", markers.columns([f"{lb}_{a}" for lb in labels for a in "xyz"]),
                 [f"{lb}_{a}" for lb in labels for a in "xyz"], markers.rate_hz, markers.units, markers.frame,
                 markers.t0_s)
    sub = fill_gaps(sub, "markers", recording.notes, max_gap_s=max_gap_s)
    p = {m: sub.data[:, 3 * i:3 * i + 3] for i, m in enumerate(used)}

    asis_mid = 0.5 * (p["RASI"] + p["LASI"])
    back = 0.5 * (p["RPSI"] + p["LPSI"]) if posterior == ["RPSI", "LPSI"] else p["SACR"]
    centre = 0.5 * (asis_mid + back)
    y = p["LASI"] - p["RASI"]
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    x = asis_mid - back
    x -= np.sum(x * y, axis=1, keepdims=True) * y
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    z = np.cross(x, y)
    R = np.stack([x, y, z], axis=-1)
    angles = orientation_angles(R)
    angles[:, 2] = np.unwrap(angles[:, 2])
    recording.notes.append(f"pelvis pose from markers {', '.join(labels)} "
                           f"({'PSIS' if len(posterior) == 2 else 'sacral marker for the PSIS midpoint'})")
    return (Stream("pelvis_position", centre, ["x", "y", "z"], markers.rate_hz, "m", "lab", markers.t0_s),
            Stream("pelvis_orientation", angles, ["list", "tilt", "rotation"], markers.rate_hz, "rad", "lab",
                   markers.t0_s))
