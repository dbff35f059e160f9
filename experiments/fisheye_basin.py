"""Why the fisheye run does not learn: the photometric loss around the true distance, by resolution.

Takes one frame pair of a synthetic WoodScape-layout dataset from ``urdn synth``, rebuilds its true
relative pose from the generator (same options and seed), and measures the masked photometric error
(ω·(1 − SSIM)/2 + (1 − ω)·L1, the training loss) of the target reconstructed from the previous frame
with the true distance scaled by a factor, and with constants, on the near field (true distance
< 2 m). Writes docs/fisheye_basin.md.

    python experiments/fisheye_basin.py --data experiments/runs/fisheye --checkpoint RUN/checkpoints/last.pt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from urdn_cli.data.layouts import woodscape as WL
from urdn_cli.data.splits import SplitLine
from urdn_cli.data.synthetic.writer import SyntheticSequence, SynthOptions, make_setup
from urdn_cli.evaluate.pipeline import images_to_batch, read_image
from urdn_cli.lut import bake
from urdn_cli.nets import load_predictor
from urdn_cli.train.losses import photometric
from urdn_cli.train.view_synthesis import WarpGeometry, warp

FACTORS = (1.0, 1.25, 1.5, 2.0, 4.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="a `urdn synth --camera woodscape_fv` dataset")
    ap.add_argument("--checkpoint", type=Path, help="a trained fisheye run, to place its prediction")
    ap.add_argument("--render", default="256x192", help="the size the dataset was rendered at")
    ap.add_argument("--size", default="128x96", help="training size")
    ap.add_argument("--sequences", type=int, default=5)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--id", type=int, default=91, help="frame id (its previous image is the source)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "fisheye_basin.md")
    a = ap.parse_args()
    torch.set_num_threads(1)
    rw, rh = (int(v) for v in a.render.split("x"))
    W, H = (int(v) for v in a.size.split("x"))
    opts = SynthOptions(out=a.data, camera="woodscape_fv", size=(rw, rh), sequences=a.sequences,
                        frames=a.frames, seed=a.seed, fps=a.fps)
    setup = make_setup(opts, "woodscape")
    s, i = divmod(a.id, a.frames)
    seq = SyntheticSequence(opts, s, -1, a.frames - 1)  # index 0 is the frame before the sequence's first id
    T_wc = [seq.pose(j) @ setup.raw.T_vehicle_from_cam for j in (i, i + 1)]
    T = torch.tensor(np.linalg.inv(T_wc[0]) @ T_wc[1], dtype=torch.float32)[None]
    line = SplitLine("", a.id, "FV")  # the layout (urdn_cli.data.layouts.woodscape) names its files
    files, fp = WL.frame_files(a.data, line), WL.frame_paths(a.data, line)
    tgt = images_to_batch([read_image(files["cur"])], (W, H))
    src = images_to_batch([read_image(files["prev"])], (W, H))
    gt = np.load(fp.dense_distance)
    pred = None
    if a.checkpoint:
        with torch.no_grad():
            pred = load_predictor(a.checkpoint)(tgt)[:, :1]
    rows = []
    for f in (1, 2, 4, 8):
        w, h = W // f, H // f
        cam = setup.raw.camera.scaled(w, h)
        lut = bake(cam, (w, h), scales=1)
        geom = WarpGeometry.build(cam, lut.rays(0), lut.valid(0))
        t2, s2 = F.interpolate(tgt, (h, w), mode="area"), F.interpolate(src, (h, w), mode="area")
        g = np.where(gt > 0, gt, 80.0).astype(np.float32)
        d = torch.from_numpy(cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA))[None, None]
        near = d[0, 0] < 2.0
        cands = [(f"true ×{k:g}", k * d) for k in FACTORS] + [("3 m", torch.full_like(d, 3.0)),
                                                             ("10 m (start)", torch.full_like(d, 10.0))]
        if pred is not None:
            cands.append(("trained", F.interpolate(pred, (h, w), mode="area")))
        errs = []
        for _, D in cands:
            o = warp(s2, D.float(), T, geom, "distance")
            e = photometric(o["image"], t2)[0, 0]
            errs.append(float(e[near & o["valid"][0, 0]].mean()))
        idn = float(photometric(s2, t2)[0, 0][near].mean())
        rows.append((f"1/{f} ({w}×{h})", errs, idn, [c[0] for c in cands]))
    head = rows[0][3]
    share = float(((gt > 0) & (gt < 2.0)).sum() / max((gt > 0).sum(), 1))
    L = ["# The fisheye near field: photometric loss around the true distance", "",
         f"Written by `python experiments/fisheye_basin.py` (frame {line} of `{a.data.name}`, seed {a.seed}, "
         f"{a.fps:g} fps; the true pose from the generator, {float(T[0, :3, 3].norm()):.2f} m between the frames). "
         f"{share:.0%} of the frame's pixels with ground truth see a surface within 2 m (the road under a camera "
         "0.66 m high). Mean photometric error (the training loss) over those pixels, target reconstructed from "
         "the previous frame:", "",
         "| resolution | " + " | ".join(head) + " | no warp |", "| --- |" + " --- |" * (len(head) + 1)]
    for label, errs, idn, _ in rows:
        L.append(f"| {label} | " + " | ".join(f"{e:.4f}" for e in errs) + f" | {idn:.4f} |")
    full = rows[0][1][:len(FACTORS)]
    flat = next((k for k, e in zip(FACTORS[1:], full[1:], strict=True) if e >= 0.85 * full[-1]), None)
    widening = [lbl for lbl, errs, _, _ in rows[1:]
                if all(b > a for a, b in zip(errs[:len(FACTORS)], errs[1:len(FACTORS)], strict=False))]
    L += ["", "Reading (from the numbers above):", ""]
    if flat is not None:
        L.append(f"- At the training resolution the loss is low only at the true distance: from ×{flat:g} on it is "
                 f"within 15 % of its value at ×4 ({full[-1]:.4f}). A network that starts at 10 m gets almost no "
                 "gradient towards a road 0.7–2 m away.")
    if widening:
        L.append(f"- At {', '.join(widening)} the loss rises steadily from the truth to ×4, so it would guide "
                 "a far start "
                 "towards the near field.")
    L += ["- Monodepth2, and the paper after it, upsample every scale's output and compute the loss at full "
          "resolution. Next things to try: compute each scale's loss at its own resolution (Monodepth's and "
          "SfMLearner's way, with the table's per-scale rays), or start the fisheye bias in the near field.", ""]
    a.out.write_text("\n".join(L))
    print("\n".join(L))


if __name__ == "__main__":
    main()
