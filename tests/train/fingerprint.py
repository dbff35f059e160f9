"""A fingerprint of training for checking that a refactor is pure: the same JSON before and after.

    python -m tests.train.fingerprint before.json   # on the old commit
    python -m tests.train.fingerprint after.json    # on the new one
    cmp before.json after.json

It holds, on the CPU with one thread: every metrics.jsonl record (timings left out) and a sha256 of
the weights of a seeded 6-step run over two epochs, and of the same run stopped at step 4 and resumed;
and the loss terms, valid pixels and a sha256 of every gradient of ``objective.compute`` for 16
settings (the ablations, native resolution, distance output, (previous, current) pairs, ego-mask
holes, two scales, no super-resolution) on a pinhole and the 190° fisheye. About a minute and a half
on one core. Bit-identical output is a claim about this machine's torch build; compare on one machine.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import torch

from tests.analytic import SceneDataset
from tests.train.train_cameras import camera, rect64, tiny_config
from urdn_cli.lut import bake
from urdn_cli.nets import DepthNet, PoseNet
from urdn_cli.train.objective import ObjectiveSettings, compute
from urdn_cli.train.trainer import Trainer, collate, read_metrics
from urdn_cli.train.training_data import TrainData
from urdn_cli.train.view_synthesis import WarpGeometry

OBJECTIVE_CASES = {
    "default": {}, "native": {"resolution": "native"}, "nobwd": {"backward_sequence": False},
    "nocross": {"cross_sequence": False}, "neither": {"backward_sequence": False, "cross_sequence": False},
    "noautomask": {"automask": False}, "noclip": {"clipping": False}, "ambiguous": {"scale_aware": False},
    "distance": {"output": "distance"},
    "native_distance_nobwd": {"resolution": "native", "output": "distance", "backward_sequence": False},
    "native_neither": {"resolution": "native", "backward_sequence": False, "cross_sequence": False},
    "scales2": {"num_scales": 2}, "pair": {}, "holes": {}, "mask_full": {}, "no_super_resolution": {},
}


def _run_print(run: Path) -> dict:
    ck = torch.load(run / "checkpoints" / "last.pt", map_location="cpu", weights_only=True)
    h = hashlib.sha256()
    for net in ("depth", "pose"):
        for k, v in sorted(ck["models"][net].items()):
            h.update(k.encode())
            h.update(v.numpy().tobytes())
    records = [{k: v for k, v in r.items() if k not in ("img_per_s", "data_wait")}
               for r in read_metrics(run / "metrics.jsonl")]
    return {"weights": h.hexdigest(), "metrics": records,
            "position": [ck["step"], ck["epoch"], ck["batch_in_epoch"]],
            "files": sorted(p.name for p in (run / "checkpoints").iterdir())}


def training(tmp: Path) -> dict:
    """A seeded 6-step run (3 steps an epoch, last.pt every 2), and the same stopped at 4 and resumed."""
    cam = rect64()
    data = TrainData(SceneDataset(cam, n=6, seed=1), cam)

    def cfg():
        return tiny_config(tmp / "luts", "max_steps=6", "checkpoint_every=2")

    Trainer(cfg(), tmp / "whole", data).run()
    Trainer(cfg(), tmp / "resumed", data).run(stop_after=4)
    Trainer(cfg(), tmp / "resumed", data, resume=True).run()
    return {"whole": _run_print(tmp / "whole"), "resumed": _run_print(tmp / "resumed")}


def objective() -> dict:
    out = {}
    for name, cam in (("rect64", rect64()), ("polynomial", camera("polynomial"))):
        lut = bake(cam, (cam.width, cam.height), scales=4)
        geoms = [WarpGeometry.build(cam if s == 0 else cam.scaled(*lut.scale_size(s)), lut.rays(s), lut.valid(s))
                 for s in range(4)]
        ds = SceneDataset(cam, n=2, seed=3)
        base = collate([ds[i] for i in range(2)])
        for case, kw in OBJECTIVE_CASES.items():
            s = ObjectiveSettings.of(**kw)
            batch = dict(base)
            if case == "pair":
                batch["pair"] = torch.tensor([True, False])
            if case == "holes":
                batch["mask"] = batch["mask"].clone()
                batch["mask"][:, :, :5, :9] = 0
            if case == "mask_full":
                batch["mask_full"] = True
            torch.manual_seed(0)
            depth = DepthNet(18, s.output, super_resolution=case != "no_super_resolution",
                             scales=tuple(range(s.loss.num_scales)))
            pose = PoseNet(18)
            res = compute(batch, depth, pose, geoms[0], s, None, geoms)
            res["loss"].backward()
            h = hashlib.sha256()
            for net in (depth, pose):
                for k, p in net.named_parameters():
                    if p.grad is not None:
                        h.update(k.encode())
                        h.update(p.grad.numpy().tobytes())
            images = hashlib.sha256(b"".join(res[k].numpy().tobytes() for k in ("depth", "recon", "mask")))
            out[f"{name}/{case}"] = {"terms": res["terms"], "valid_pixels": res["valid_pixels"],
                                     "empty": res["empty"], "moving": res["moving"].tolist(),
                                     "gradients": h.hexdigest(), "images": images.hexdigest()}
    return out


def main(argv: list[str]) -> None:
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        result = {"training": training(Path(tmp)), "objective": objective()}
    text = json.dumps(result, sort_keys=True, indent=1) + "\n"
    if len(argv) > 1:
        Path(argv[1]).write_text(text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main(sys.argv)
