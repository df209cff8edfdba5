"""CCSDS Orbit Ephemeris Messages (KVN, XML or JSON) through ``brahe.ccsds.OEM``: measured
positions read from any ``REF_FRAME`` / ``TIME_SYSTEM`` of :mod:`oed.measurements.conversion`
(with the position block of the ``COVARIANCE`` blocks as per-fix covariance), and the
measurements or a fitted trajectory with its covariance written out.

brahe parses and writes the message; its covariance blocks (km^2, km^2/s, km^2/s^2 as CCSDS
prescribes) are exchanged through brahe's JSON form of the message, the only place its Python
API exposes them.
"""

from __future__ import annotations

import json
import re
from datetime import datetime
from pathlib import Path

import numpy as np

from oed.measurements.conversion import (
    canonical_frame,
    canonical_time_system,
    resolve_declaration,
    to_gcrf,
)
from oed.measurements.core import MeasurementFileError, check_arrays

__all__ = ["looks_like_oem", "read_oem", "write_measurements_oem", "write_trajectory_oem"]

_KVN_DATA_LINE = re.compile(r"^\s*\d{4}-(\d{2}-\d{2}|\d{3})T")
_KVN_COV_EPOCH = re.compile(r"^\s*EPOCH\s*=")
KM2_TO_M2 = 1.0e6


def looks_like_oem(text: str) -> bool:
    """Whether ``text`` is a CCSDS OEM (KVN header, XML or JSON)."""
    head = text.lstrip()[:4096]
    return "CCSDS_OEM_VERS" in head or head.startswith(("<", "{"))


def _lower_triangle(values, where: str) -> np.ndarray:
    rows = [list(map(float, r)) for r in values]
    if len(rows) != 6 or any(len(r) != k + 1 for k, r in enumerate(rows)):
        raise MeasurementFileError(f"{where}: expected a 6x6 lower-triangular covariance")
    C = np.zeros((6, 6))
    for k, r in enumerate(rows):
        C[k, : k + 1] = r
    return C + np.tril(C, -1).T


def read_oem(path: Path, text: str, *, frame: str | None = None, time_system: str | None = None) -> dict:
    """Parse an OEM and rotate its states (and covariances) to the GCRF.

    Args:
        path: the file (for messages).
        text: its content.
        frame, time_system: what the caller declared (``--frame`` / ``--time-system``); each
            segment's ``REF_FRAME`` / ``TIME_SYSTEM`` must agree.

    Returns:
        ``{"epochs", "positions_m" (m, 3) GCRF, "covariance_m2" (m, 3, 3) GCRF or None,
        "where" (the states' lines), "covariance_where" (the lines of their covariance
        blocks), "frame", "time_system"}`` (the first segment's frame and time system).

    Raises:
        MeasurementFileError: unreadable, an unknown or conflicting frame or time system, a
            centre other than the Earth, a covariance without its state.
    """
    from brahe.ccsds import OEM

    try:
        oem = OEM.from_str(text)
        segments_json = json.loads(oem.to_json_string(True))["segments"]
    except Exception as exc:  # brahe raises its own error types
        raise MeasurementFileError(f"{path}: not a readable CCSDS OEM: {exc}") from None
    lines = text.splitlines()
    data_lines = [i for i, ln in enumerate(lines, start=1) if _KVN_DATA_LINE.match(ln)]
    cov_lines = [i for i, ln in enumerate(lines, start=1) if _KVN_COV_EPOCH.match(ln)]
    n_states = sum(len(seg.states) for seg in oem.segments)
    kvn = len(data_lines) == n_states
    where = [f"line {ln}" for ln in data_lines] if kvn else [f"state {i + 1}" for i in range(n_states)]
    epochs, positions, covs, frames, scales = [], [], [], [], []
    cov_where = list(where)
    n_cov = 0
    for k, (seg, sj) in enumerate(zip(oem.segments, segments_json)):
        here = f"{path}: segment {k + 1}"
        if str(seg.center_name).upper() != "EARTH":
            raise MeasurementFileError(f"{here}: CENTER_NAME = {seg.center_name}; expected EARTH")
        fr = resolve_declaration("frame", canonical_frame(seg.ref_frame, f"{here}: REF_FRAME"), here, frame)
        ts = resolve_declaration("time system", canonical_time_system(seg.time_system, f"{here}: TIME_SYSTEM"),
                                 here, time_system)
        seg_epochs = [sv.epoch for sv in seg.states]
        first = len(epochs)
        seg_cov = np.full((len(seg_epochs), 3, 3), np.nan)
        for cj in sj.get("covariances", []):
            cw = f"{path}: line {cov_lines[n_cov]}" if len(cov_lines) > n_cov and kvn else f"{here}: covariance"
            n_cov += 1
            cfr = canonical_frame(cj.get("COV_REF_FRAME", seg.ref_frame), f"{cw}: COV_REF_FRAME")
            if cfr != fr:
                raise MeasurementFileError(f"{cw}: COV_REF_FRAME {cj['COV_REF_FRAME']} differs from REF_FRAME "
                                           f"{seg.ref_frame}; give the covariance in the states' frame")
            stamp = str(cj.get("EPOCH"))
            match = [i for i, st in enumerate(sj.get("states", [])) if st.get("EPOCH") == stamp]
            if not match:
                raise MeasurementFileError(f"{cw}: covariance EPOCH {stamp} matches no state of the segment")
            seg_cov[match[0]] = _lower_triangle(cj["values"], cw)[:3, :3] * KM2_TO_M2
            cov_where[first + match[0]] = cw.split(": ", 1)[1]
        pos = np.array([sv.position for sv in seg.states], dtype=float).reshape(-1, 3)
        has_cov = bool(np.any(~np.isnan(seg_cov)))
        pos, cov = to_gcrf(fr, seg_epochs, pos, seg_cov if has_cov else None)
        epochs += seg_epochs
        positions.append(pos)
        covs.append(cov if cov is not None else np.full((len(seg_epochs), 3, 3), np.nan))
        frames.append(fr)
        scales.append(ts)
    P = np.vstack(positions) if positions else np.zeros((0, 3))
    C = np.concatenate(covs) if covs else np.zeros((0, 3, 3))
    return {"epochs": epochs, "positions_m": P, "covariance_m2": C if np.any(~np.isnan(C)) else None,
            "where": where, "covariance_where": cov_where, "frame": frames[0] if frames else None, "time_system": scales[0] if scales else None}


def _new_oem(originator: str, object_name: str, object_id: str, start, stop):
    """An OEM with one empty GCRF / UTC segment from ``start`` to ``stop`` (brahe ``Epoch``)."""
    from brahe.ccsds import OEM

    oem = OEM(originator=originator)
    oem.add_segment(object_name=object_name, object_id=object_id, center_name="EARTH", ref_frame="GCRF",
                    time_system="UTC", start_time=start, stop_time=stop)
    return oem


def write_measurements_oem(path: str | Path, times_s, positions_m, epoch: datetime, *, velocities_m_s=None,
                           object_name: str = "SPACECRAFT", object_id: str = "UNKNOWN",
                           originator: str = "thrust-oed", fmt: str = "KVN") -> Path:
    """Write measurements as a CCSDS OEM (GCRF, UTC) through ``brahe.ccsds.OEM``.

    Args:
        path: output file.
        times_s: (m,) seconds since ``epoch``.
        positions_m: (m, 3) GCRF positions, metres (KVN stores km with 6 decimals: 1 mm).
        epoch: UTC datetime the times count from.
        velocities_m_s: (m, 3) velocities, m/s; OEM requires them, so when omitted they are
            finite-difference estimates from the positions (``numpy.gradient``).
        fmt: ``"KVN"``, ``"XML"`` or ``"JSON"``.

    Returns:
        The path written.
    """
    from oed.frames import brahe_epoch  # lazily: frames imports casadi

    t, p = check_arrays(times_s, positions_m)
    if velocities_m_s is None:
        v = np.gradient(p, t, axis=0) if t.size > 1 else np.zeros_like(p)
    else:
        v = np.asarray(velocities_m_s, dtype=float).reshape(p.shape)
    ref = brahe_epoch(epoch)
    oem = _new_oem(originator, object_name, object_id, ref + float(t[0]), ref + float(t[-1]))
    seg = oem.segments[0]
    for ti, pi, vi in zip(t.tolist(), p.tolist(), v.tolist()):
        seg.add_state(epoch=ref + ti, position=pi, velocity=vi)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(oem.to_string(fmt))
    return path


def write_trajectory_oem(path: str | Path, times_s, states, covariance, epoch: datetime, *,
                         object_name: str = "SPACECRAFT", object_id: str = "UNKNOWN",
                         originator: str = "thrust-oed", comment: str | None = None) -> Path:
    """Write a fitted trajectory with its 6x6 covariance per state as a CCSDS OEM (KVN,
    GCRF, UTC) with ``COVARIANCE`` blocks, through ``brahe.ccsds.OEM``.

    Args:
        path: output file.
        times_s: (n,) seconds since ``epoch``.
        states: (n, 6) GCRF states, m and m/s.
        covariance: (n, 6, 6) state covariances, m^2, m^2/s, m^2/s^2 (written in km units).
        epoch: UTC datetime the times count from.
        comment: an optional comment line for the segment (what the covariance contains).

    Returns:
        The path written; ``brahe.ccsds.OEM.from_file`` reads it back.
    """
    from brahe.ccsds import OEM

    from oed.frames import brahe_epoch

    t = np.asarray(times_s, dtype=float).reshape(-1)
    X = np.asarray(states, dtype=float).reshape(t.size, 6)
    P = np.asarray(covariance, dtype=float).reshape(t.size, 6, 6)
    ref = brahe_epoch(epoch)
    oem = _new_oem(originator, object_name, object_id, ref + float(t[0]), ref + float(t[-1]))
    seg = oem.segments[0]
    for ti, xi in zip(t.tolist(), X):
        seg.add_state(epoch=ref + ti, position=xi[:3].tolist(), velocity=xi[3:].tolist())
    doc = json.loads(oem.to_json_string(True))
    stamps = [s["EPOCH"] for s in doc["segments"][0]["states"]]
    km = 1e-6  # m^2 -> km^2 (km^2/s, km^2/s^2 alike)
    doc["segments"][0]["covariances"] = [
        {"EPOCH": st, "COV_REF_FRAME": "GCRF", "values": [[float(c[i, j] * km) for j in range(i + 1)] for i in range(6)]}
        for st, c in zip(stamps, P)]
    if comment:
        doc["segments"][0].setdefault("metadata", {})["COMMENT"] = [comment]
    out = OEM.from_str(json.dumps(doc))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(out.to_string("KVN"))
    return path
