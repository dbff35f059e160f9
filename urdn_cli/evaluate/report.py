"""Formatting an evaluation: the rich table (a row of the paper's Table 1), the JSON report file,
the per-image CSV and the error plot (PNG)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..fsutil import atomic_path, write_text_atomic
from ..strictjson import dumps
from .metrics import LOWER_IS_BETTER, METRICS

HEADERS = {"abs_rel": "Abs Rel", "sq_rel": "Sq Rel", "rmse": "RMSE", "rmse_log": "RMSE log",
           "a1": "δ<1.25", "a2": "δ<1.25²", "a3": "δ<1.25³"}


def table(report: dict):
    """A rich Table: one row, the seven metrics, lower-is-better columns first as in Table 1."""
    from rich.table import Table

    gt = report["ground_truth"]
    title = (f"{report['split']} · {report['n_images']} images · GT {gt['source']} ({gt['camera']}, {gt['value']})"
             f" · cap {report['max_depth']:g} m"
             + {"garg": " · Garg crop", "garg_rays": " · Garg crop (by rays, of the rectified camera)"}.get(
                 report["crop"], "")
             + (" · every gt > 0" if report.get("mask") == "positive" else "")
             + (" · median scaling" if report["median_scaling"] else ""))
    t = Table(title=title)
    t.add_column("evaluated")
    for k in METRICS:
        t.add_column(HEADERS[k] + (" ↓" if LOWER_IS_BETTER[k] else " ↑"), justify="right")
    ev = report["evaluated"]
    name = Path(ev.get("checkpoint") or ev.get("predictions") or "?").name
    by = report.get("by_calibration") or {}
    if len(by) > 1:  # one row per calibration, then the total
        t.add_column("best const. abs rel", justify="right")
        for key, r in by.items():
            c = r.get("best_constant")
            t.add_row(f"{key} ({r['n_images']})", *(f"{r['metrics'][k]:.3f}" for k in METRICS),
                      f"{c['abs_rel']:.3f}" if c else "-")
        t.add_row(f"{name} (all {report['n_images']})", *(f"{report['metrics'][k]:.3f}" for k in METRICS), "",
                  style="bold")
        return t
    t.add_row(name, *(f"{report['metrics'][k]:.3f}" for k in METRICS))
    return t


def write_report(report: dict, path: str | Path) -> Path:
    """The JSON report, atomically (strict JSON: a figure that is not finite is ``null``)."""
    return write_text_atomic(path, dumps(report, indent=2) + "\n")


def write_per_image_csv(rows: list[dict], path: str | Path) -> Path:
    """One row per image: index, line, calibration, sequence, n_pixels, ratio, the seven metrics, and the
    best constant's abs_rel on the image (the split's, the image's calibration's; empty when not computed)."""
    buf = io.StringIO()
    cols = ["index", "line", "calibration", "sequence", "n_pixels", "ratio", *METRICS, "constant_abs_rel",
            "calibration_constant_abs_rel"]
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r.get(k, '')}" if not isinstance(r.get(k), float) else f"{r[k]:.9g}") for k in cols})
    return write_text_atomic(path, buf.getvalue())


def write_plot(result, path: str | Path) -> Path:
    """PNG: abs_rel and RMSE per ground-truth distance bin (left), one image's error map (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bd = result.by_distance
    edges, cnt = np.asarray(bd["edges"]), np.asarray(bd["count"])
    centres = 0.5 * (edges[1:] + edges[:-1])
    has = cnt > 0
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1, 1.6]})
    ax.plot(centres[has], bd["abs_rel_sum"][has] / cnt[has], "o-", label="abs rel")
    ax.set_xlabel(f"ground-truth {result.report['ground_truth']['value']} (m)")
    ax.set_ylabel("abs rel")
    axr = ax.twinx()
    axr.plot(centres[has], np.sqrt(bd["sq_sum"][has] / cnt[has]), "s--", color="tab:red", label="RMSE")
    axr.set_ylabel("RMSE (m)", color="tab:red")
    ax.set_title("error against distance")
    ax.grid(alpha=0.3)
    s = result.sample
    if s is not None:
        h, w = s["shape"]
        rows, cols = s["index"] // w, s["index"] % w
        err = np.abs(s["gt"] - s["pred"]) / s["gt"]
        sc = ax2.scatter(cols, rows, c=err, s=2, cmap="magma", vmin=0,
                         vmax=min(1.0, max(0.3, float(np.percentile(err, 95)))))
        ax2.set_xlim(0, w)
        ax2.set_ylim(h, 0)
        ax2.set_aspect("equal")
        ax2.set_title(f"abs rel error at the LiDAR pixels: {s['line']}", fontsize=9)
        fig.colorbar(sc, ax=ax2, fraction=0.03)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    return Path(path)
