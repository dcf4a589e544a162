"""The laboratory frame of a C3D file: which file axis is up and which the subject walks along.

Evidence, in order of trust (issue 11):

1. **Vertical.** The force plates' surface normals (from FORCE_PLATFORM:CORNERS); the sign puts
   the markers above the plates. Then ``POINT:Y_SCREEN`` (the axis a lab's software draws
   upwards), then the markers themselves (the axis of a body's height, head above feet).
2. **Forward.** The markers' progression (the body's horizontal travel over the trial, at least
   1 m), then the row of plates (from the plate loaded first to the one loaded last), then
   ``POINT:X_SCREEN``.

Both are snapped to the nearest file axis, so the rotation is a signed permutation and every
number is carried over exactly. ``lab = R @ file`` with lab x forward, y left, z up.
"""

from __future__ import annotations

import warnings

import numpy as np

_AXES = ("x", "y", "z")
_HEAD = ("head", "fhd", "bhd", "c7", "clav", "strn", "t10")
_FEET = ("hee", "toe", "ank", "mt", "cal")


def axis_name(v: np.ndarray) -> str:
    i = int(np.argmax(np.abs(v)))
    return ("+" if v[i] > 0 else "-") + _AXES[i]


def _snap(v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    i = int(np.argmax(np.abs(v)))
    out[i] = 1.0 if v[i] > 0 else -1.0
    return out


def _screen(c, name: str) -> np.ndarray | None:
    try:
        value = c["parameters"]["POINT"][name]["value"]
    except KeyError:
        return None
    text = str(value[0]).strip().upper() if len(value) else ""
    if len(text) == 2 and text[0] in "+-" and text[1] in "XYZ":
        v = np.zeros(3)
        v["XYZ".index(text[1])] = 1.0 if text[0] == "+" else -1.0
        return v
    return None


def lab_frame_of(c, xyz: np.ndarray | None, names: list[str], plates: list[dict], point_rate: float,
                 file_events: list[dict] | None = None) -> tuple[np.ndarray, dict]:
    """``(R, lab_frame)``: R (3, 3) with lab = R @ file, and the INTERFACE.md ``lab_frame`` document."""
    notes: list[str] = []
    y_screen, x_screen = _screen(c, "Y_SCREEN"), _screen(c, "X_SCREEN")
    centroid = None
    if xyz is not None and xyz.size:
        with np.errstate(all="ignore"):
            with warnings.catch_warnings():  # frames where no marker is seen give NaN, quietly
                warnings.simplefilter("ignore", RuntimeWarning)
                centroid = np.nanmean(xyz, axis=1)  # (frames, 3)

    # --- vertical --------------------------------------------------------------------------
    up, how = None, None
    if plates:
        normal = _snap(np.sum([np.sign(p["normal"] @ _snap(plates[0]["normal"])) * p["normal"] for p in plates],
                              axis=0))
        surface = float(np.mean([p["centre"] @ normal for p in plates]))
        above = None
        if centroid is not None and np.isfinite(centroid).any():
            above = float(np.nanmedian(centroid @ normal)) - surface
        if above is not None and abs(above) > 0.1:
            up, how = (normal if above > 0 else -normal), "force-plate normals (markers above the plates)"
        elif y_screen is not None and abs(y_screen @ normal) > 0.5:
            up, how = (normal if y_screen @ normal > 0 else -normal), "force-plate normals (sign from POINT:Y_SCREEN)"
        else:
            up = normal if normal @ np.array([0, 0, 1.0]) >= 0 and abs(normal[2]) > 0.5 else (
                normal if normal.sum() > 0 else -normal)
            how = "force-plate normals (sign assumed)"
    if up is None and y_screen is not None:
        up, how = y_screen, "POINT:Y_SCREEN"
    if up is None and xyz is not None:
        up, how = _up_from_markers(xyz, names)
    if up is None:
        up, how = np.array([0.0, 0.0, 1.0]), "nothing in the file tells; +z assumed"
    notes.append(f"vertical {axis_name(up)} from {how}")

    # --- forward ---------------------------------------------------------------------------
    fwd, fhow = None, None
    horizontal = np.eye(3)[np.abs(np.eye(3) @ up) < 0.5]
    if centroid is not None:
        ok = np.flatnonzero(np.isfinite(centroid).all(axis=1))
        if ok.size >= 2:
            travel = centroid[ok[-1]] - centroid[ok[0]]
            travel = travel - (travel @ up) * up
            if np.linalg.norm(travel) >= 1.0:
                fwd, fhow = _snap(travel), f"marker progression ({np.linalg.norm(travel):.2f} m)"
                off = np.degrees(np.arccos(min(1.0, abs(travel @ fwd) / np.linalg.norm(travel))))
                if off > 20:
                    notes.append(f"the walk is {off:.0f}° off the nearest file axis; that axis taken as forward")
    if fwd is None and len(plates) >= 2:
        order = []
        for p in plates:
            vertical = p["force"] @ (p["normal"])
            loaded = np.flatnonzero(np.abs(vertical) >= 20.0)
            if loaded.size:
                order.append((int(loaded[0]), p["centre"]))
        if len(order) >= 2:
            order.sort(key=lambda o: o[0])
            d = order[-1][1] - order[0][1]
            d = d - (d @ up) * up
            if np.linalg.norm(d) > 0.2:
                fwd, fhow = _snap(d), "the order in which the plates were loaded"
    if fwd is None and x_screen is not None and abs(x_screen @ up) < 0.5:
        fwd, fhow = x_screen, "POINT:X_SCREEN"
    if fwd is None:
        fwd, fhow = horizontal[0], "nothing in the file tells (no progression); first horizontal axis kept"
    notes.append(f"forward {axis_name(fwd)} from {fhow}")
    left = np.cross(up, fwd)
    R = np.vstack([fwd, left, up])
    if not np.allclose(R, np.eye(3)):
        notes.append(f"file axes turned: lab x = file {axis_name(fwd)}, y = file {axis_name(left)}, "
                     f"z = file {axis_name(up)}")
    return R, {"vertical": axis_name(up), "forward": axis_name(fwd), "notes": notes}


def _up_from_markers(xyz: np.ndarray, names: list[str]) -> tuple[np.ndarray | None, str | None]:
    """The axis of the body's height: head markers above foot markers (None when the labels do not tell)."""
    low = [i for i, n in enumerate(names) if any(k in n.lower() for k in _FEET)]
    high = [i for i, n in enumerate(names) if any(k in n.lower() for k in _HEAD)]
    if low and high:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            d = np.nanmedian(np.nanmean(xyz[:, high], axis=1) - np.nanmean(xyz[:, low], axis=1), axis=0)
        if np.isfinite(d).all() and np.max(np.abs(d)) > 0.3:
            return _snap(d), "head markers above foot markers"
    return None, None
