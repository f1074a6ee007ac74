"""Point records and the on-disk store of a sweep (one file per finished point; resume)."""
from __future__ import annotations
import json
import logging
import math
import os
import pickle
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
import numpy as np
from gearfmu.sweep.spec import _POINTS_DIR


# ------------------------------------------------------------------------------------------
# records and the on-disk store
# ------------------------------------------------------------------------------------------
@dataclass
class PointRecord:
    """One finished sweep point.

    Attributes
    ----------
    branch : str
        ``"up"``, ``"down"`` or ``"independent"``.
    index : int
        Position in its branch's chain.
    value : float
        Parameter value.
    status : str
        ``"ok"`` or ``"failed"``.
    error : str
        ``"Type: message"`` of a failure ("" if ok).
    classification : dict or None
        :meth:`gearfmu.postprocess.Classification.as_dict` of the points, if any.
    points : ndarray or None
        Poincare points (N, d).
    result : dict
        The point function's other results (scalars and arrays).
    state : object
        State handed to the next point of the chain (for a failure: the fallback state).
    elapsed : float
        Wall time of the point function [s].
    reused : bool
        Loaded from the store instead of computed in this run.
    traceback : str
        Traceback of a failure.
    """

    branch: str
    index: int
    value: float
    status: str
    error: str = ""
    classification: dict | None = None
    points: np.ndarray | None = None
    result: dict = field(default_factory=dict)
    state: Any = None
    elapsed: float = 0.0
    reused: bool = False
    traceback: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def label(self) -> str:
        """Classification label (``"period-2"``, ``"chaotic"``, ...), ``"failed"`` or ``""``."""
        if not self.ok:
            return "failed"
        return self.classification["label"] if self.classification else ""


def _value_tag(value: float) -> str:
    return repr(float(value)).replace("/", "_")


def _json_scalar(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else repr(f)
    if v is None or isinstance(v, str):
        return v
    return None


class PointStore:
    """One ``.npz`` file per finished point under ``<out_dir>/points``, keyed by branch,
    index and value, written atomically (temporary file in the same directory, then
    :func:`os.replace`). States that are not numeric arrays are stored pickled; the store is
    meant to be read back only by the process family that wrote it."""

    def __init__(self, out_dir):
        self.root = Path(out_dir)
        self.dir = self.root / _POINTS_DIR

    def path(self, branch: str, index: int, value: float) -> Path:
        return self.dir / f"{branch}-{index:05d}-{_value_tag(value)}.npz"

    def save(self, rec: PointRecord) -> Path:
        self.dir.mkdir(parents=True, exist_ok=True)
        scalars, arrays = {}, {}
        for k, v in rec.result.items():
            s = _json_scalar(v)
            if s is not None or v is None:
                scalars[k] = s
            elif isinstance(v, np.ndarray) and v.dtype != object:
                arrays["result__" + k] = v
            else:
                try:
                    json.dumps(v)
                    scalars[k] = v
                except (TypeError, ValueError):
                    scalars[k] = repr(v)
        meta = {"branch": rec.branch, "index": rec.index, "value": float(rec.value), "status": rec.status,
                "error": rec.error, "traceback": rec.traceback, "classification": rec.classification,
                "result": scalars, "elapsed": rec.elapsed}
        data = {"meta": np.array(json.dumps(meta, default=_json_scalar))}
        if rec.points is not None:
            data["points"] = np.asarray(rec.points, dtype=float)
        st = rec.state
        if isinstance(st, np.ndarray) and st.dtype.kind in "fiub":
            data["state"] = st
        elif st is not None:
            data["state_pickle"] = np.frombuffer(pickle.dumps(st), dtype=np.uint8)
        data.update(arrays)
        final = self.path(rec.branch, rec.index, rec.value)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=self.dir)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return final

    def load(self, path: Path) -> PointRecord:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            points = z["points"] if "points" in z.files else None
            if "state" in z.files:
                state = z["state"]
            elif "state_pickle" in z.files:
                state = pickle.loads(z["state_pickle"].tobytes())
            else:
                state = None
            result = dict(meta.get("result", {}))
            for k in z.files:
                if k.startswith("result__"):
                    result[k[len("result__"):]] = z[k]
        return PointRecord(meta["branch"], int(meta["index"]), float(meta["value"]), meta["status"],
                           meta.get("error", ""), meta.get("classification"), points, result, state,
                           float(meta.get("elapsed", 0.0)), True, meta.get("traceback", ""))

    def load_all(self) -> dict[tuple[str, int, float], PointRecord]:
        """Every readable point file, by (branch, index, value); unreadable files are skipped
        with a warning (a crash can leave at most a temporary file, which is ignored)."""
        out = {}
        if not self.dir.is_dir():
            return out
        for p in sorted(self.dir.glob("*.npz")):
            if p.name.startswith(".tmp-"):
                continue
            try:
                rec = self.load(p)
            except Exception as exc:  # noqa: BLE001 - a damaged file means "not done"
                logging.getLogger(__name__).warning("ignoring unreadable point file %s: %s", p, exc)
                continue
            out[(rec.branch, rec.index, rec.value)] = rec
        return out

    def clear(self) -> None:
        if self.dir.is_dir():
            for p in self.dir.glob("*.npz"):
                p.unlink()
