"""The Pareto front of a tuning run: non-dominated points, the knee, JSON/CSV/PNG (design.md §7.2).

``front.json`` is a list of points sorted by ITAE, each ``{"params": {NAME: value},
"objectives": {"itae": ..., "ise": ...}, "rmse": {axis: mean RMSE}, "generation": g}``;
``front.csv`` the same as columns; ``front.png`` ITAE against ISE for every flown individual
(the view spans the front and Table 2), the front, Table 2's point and the knee point. The
knee is the front point farthest from the straight line through the front's two extreme
points, in objectives normalised to [0, 1] over the front (with fewer than three points: the
one with the smallest normalised sum).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

__all__ = ["non_dominated", "knee_index", "write_front", "plot_front"]


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Indices of the rows of ``F`` (N, 2) no other row dominates (first of exact duplicates kept)."""
    F = np.asarray(F, dtype=float)
    keep = []
    for i in range(F.shape[0]):
        le = np.all(F <= F[i], axis=1)
        lt = np.any(F < F[i], axis=1)
        dominated = np.any(le & lt)
        dup_before = np.any(np.all(F[:i] == F[i], axis=1)) if i else False
        if not dominated and not dup_before:
            keep.append(i)
    return np.array(keep, dtype=int)


def knee_index(F: np.ndarray) -> int:
    """Index (into ``F``, a front sorted by the first objective) of the knee point."""
    F = np.asarray(F, dtype=float)
    if F.shape[0] == 0:
        raise ValueError("empty front")
    span = F.max(axis=0) - F.min(axis=0)
    N = (F - F.min(axis=0)) / np.where(span > 0, span, 1.0)
    if F.shape[0] < 3:
        return int(np.argmin(N.sum(axis=1)))
    a, b = N[np.argmin(N[:, 0])], N[np.argmax(N[:, 0])]
    d = b - a
    norm = float(np.hypot(*d))
    if norm == 0.0:
        return 0
    dist = np.abs(d[0] * (N[:, 1] - a[1]) - d[1] * (N[:, 0] - a[0])) / norm
    return int(np.argmax(dist))


def write_front(out_dir: Path, points: list[dict]) -> None:
    """front.json and front.csv of ``points`` (already the front, sorted)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    _atomic(out_dir / "front.json", json.dumps(points, indent=2) + "\n")
    names = list(points[0]["params"]) if points else []
    axes = list(points[0]["rmse"]) if points else []
    tmp = out_dir / "front.csv.tmp"
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["itae", "ise", *names, *[f"rmse_{a}" for a in axes], "generation"])
        for p in points:
            w.writerow([repr(p["objectives"]["itae"]), repr(p["objectives"]["ise"]),
                        *[repr(p["params"][n]) for n in names], *[repr(p["rmse"][a]) for a in axes],
                        p["generation"]])
    tmp.replace(out_dir / "front.csv")


def plot_front(path: Path, all_F: np.ndarray, front_F: np.ndarray, knee: int | None,
               table2: tuple[float, float] | None, title: str) -> None:
    """ITAE against ISE: every individual, the front, Table 2 and the knee."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if len(all_F):
        ax.scatter(all_F[:, 1], all_F[:, 0], s=10, c="0.7", label="evaluated")
    if len(front_F):
        order = np.argsort(front_F[:, 1])
        ax.plot(front_F[order, 1], front_F[order, 0], "o-", c="C0", ms=4, label="Pareto front")
    if table2 is not None:
        ax.scatter([table2[1]], [table2[0]], marker="*", s=160, c="C3", zorder=5, label="Table 2 gains")
    if knee is not None and len(front_F):
        ax.scatter([front_F[knee, 1]], [front_F[knee, 0]], marker="D", s=70, facecolors="none",
                   edgecolors="k", linewidths=1.5, zorder=6, label="knee")
    key = np.vstack([front_F.reshape(-1, 2)] + ([np.array([table2])] if table2 is not None else []))
    if len(key):  # the view: the front and Table 2, with a margin (far individuals fall outside)
        lo, hi = key.min(axis=0), key.max(axis=0)
        pad = np.maximum(0.15 * (hi - lo), 0.05 * np.abs(hi))
        ax.set_xlim(lo[1] - pad[1], hi[1] + pad[1])
        ax.set_ylim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_xlabel("ISE [s]")
    ax.set_ylabel("ITAE [s²]")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
