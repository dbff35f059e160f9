"""Hostile HDF5 ray tables (issue 25, part A): a table is read only when it reads nothing outside itself
and declares what the schema says, checked before any dataset is read (``urdn_cli/lut/h5safe.py``).

Each case builds its input here with h5py from a freshly baked 64x32 table and asserts, for
``lut info``, ``lut check`` (and training where named): exit 2, one stderr line naming the file and
the cause, the inputs unchanged, nothing new on disk.
"""

from __future__ import annotations

import os
import shutil

import h5py
import numpy as np
import pytest

from urdn_cli import lut
from urdn_cli.cameras import create

from .harness import Untouched, cli_under_cap, invoke, one_error_line, one_error_line_proc


def _camera():
    return create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A valid 64x32 table of two scales (baked once; each test copies it)."""
    return lut.save(lut.bake(_camera(), (64, 32), scales=2), tmp_path_factory.mktemp("good") / "t.h5")


@pytest.fixture()
def table(good, tmp_path):
    path = tmp_path / "t.h5"
    shutil.copyfile(good, path)
    return path


def _replace_rays(path, make) -> None:
    """Replace ``scale_0/rays`` of the table at ``path`` by ``make(group)`` (which creates the new member)."""
    with h5py.File(path, "a") as f:
        del f["scale_0/rays"]
        make(f["scale_0"])


def _refused_by_info_and_check(tmp_path, path, *needles: str) -> None:
    for cmd in (("lut", "info", path), ("lut", "info", path, "--json"), ("lut", "check", path)):
        with Untouched(tmp_path) as u:
            r = invoke(*cmd)
        one_error_line(r, str(path), *needles)
        assert r.stdout == ""
        u.assert_unchanged()


def _outside(tmp_path, good):
    """A second HDF5 file holding valid rays of the table's scale 0 at ``/rays``."""
    other = tmp_path / "other.h5"
    with h5py.File(good) as src, h5py.File(other, "w") as f:
        f["rays"] = src["scale_0/rays"][()]
    return other


def test_the_good_table_is_read(good, tmp_path):
    """The control: the fixture's table passes info and check, so each refusal below is the hostile part's."""
    assert invoke("lut", "info", good, "--json").exit_code == 0
    assert invoke("lut", "check", good).exit_code == 0


def test_external_raw_storage_is_refused(table, good, tmp_path):
    """scale_0/rays stored in another file holding valid float bytes: before, info and check read it (exit 0)."""
    raw = tmp_path / "raw.bin"
    with h5py.File(good) as f:
        rays = f["scale_0/rays"][()]
    raw.write_bytes(rays.tobytes())
    _replace_rays(table, lambda g: g.create_dataset("rays", rays.shape, "f4",
                                                    external=[(str(raw), 0, rays.nbytes)]))
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays", "external raw storage", "raw.bin")


@pytest.mark.slow  # a child process under an address-space cap: ~4-10 s
def test_a_fifo_as_external_storage_is_refused_without_opening_it(table, tmp_path):
    """Opening the FIFO would block for ever; the child's timeout turns a regression into a failure."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    _replace_rays(table, lambda g: g.create_dataset("rays", (32, 64, 3), "f4",
                                                    external=[(str(fifo), 0, h5py.h5f.UNLIMITED)]))
    with Untouched(tmp_path) as u:
        p = cli_under_cap(["lut", "check", table], timeout=60)
    one_error_line_proc(p, str(table), "external raw storage", "fifo")
    u.assert_unchanged()


def test_an_external_link_is_refused(table, good, tmp_path):
    other = _outside(tmp_path, good)

    def make(g):
        g["rays"] = h5py.ExternalLink(str(other), "/rays")

    _replace_rays(table, make)
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays is an external link", "other.h5")


def test_a_soft_link_leading_out_is_refused(table, good, tmp_path):
    """A soft link to a path of the file that is itself an external link: the soft link is refused."""
    other = _outside(tmp_path, good)
    with h5py.File(table, "a") as f:
        f["elsewhere"] = h5py.ExternalLink(str(other), "/")
    _replace_rays(table, lambda g: g.__setitem__("rays", h5py.SoftLink("/elsewhere/rays")))
    _refused_by_info_and_check(tmp_path, table, "link")
    with h5py.File(table, "a") as f:  # the soft link alone (the external one gone) is refused too
        del f["elsewhere"]
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays is a soft link to /elsewhere/rays")


def test_a_virtual_dataset_is_refused(table, good, tmp_path):
    other = _outside(tmp_path, good)

    def make(g):
        layout = h5py.VirtualLayout(shape=(32, 64, 3), dtype="f4")
        layout[...] = h5py.VirtualSource(str(other), "rays", shape=(32, 64, 3))
        g.create_virtual_dataset("rays", layout)

    _replace_rays(table, make)
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays is a virtual dataset")


@pytest.mark.parametrize("fid, words", [
    (32004, "filter 32004, which would load a plugin"),  # lz4: not built in, HDF5 would search its plugin folder
    (1, "is compressed (deflate"),  # built in, but its output grows until the stream ends: a bomb
])
def test_plugin_and_compression_filters_are_refused(table, tmp_path, fid, words):
    from h5py import h5d, h5p, h5s, h5t, h5z

    def make(g):
        dcpl = h5p.create(h5p.DATASET_CREATE)
        dcpl.set_chunk((8, 8, 3))
        dcpl.set_filter(fid, h5z.FLAG_OPTIONAL, (4,) if fid == 1 else ())
        h5d.create(g.id, b"rays", h5t.NATIVE_FLOAT, h5s.create_simple((32, 64, 3)), dcpl=dcpl)

    _replace_rays(table, make)
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays", words)


def _huge(path, w: int, h: int) -> None:
    """A table of one scale declaring (h, w): chunked, never written, a few KB on disk."""
    with h5py.File(path, "w") as f:
        f.attrs.update({"format": "urdn-lut/1", "model": "rectilinear", "calibration": _camera().to_yaml(),
                        "calibration_sha256": "0" * 64, "size": np.array([w, h]), "num_scales": 1,
                        "urdn_version": "0"})
        g = f.create_group("scale_0")
        g.create_dataset("rays", (h, w, 3), "f4", chunks=(256, 256, 3))
        g.create_dataset("valid", (h, w), "?", chunks=(256, 256))
        g.attrs["size"] = np.array([w, h])
        g.attrs["roundtrip_max_px"] = 0.0


@pytest.mark.slow  # a child process under an address-space cap: ~4-10 s
def test_a_small_file_declaring_a_huge_table_is_refused_before_reading(tmp_path):
    """16384x8192 (1.6 GB of rays) in a few KB: refused under a 1.5 GiB address-space cap (a read fails
    with MemoryError instead)."""
    path = tmp_path / "huge.h5"
    _huge(path, 16384, 8192)
    assert path.stat().st_size < 64 << 10
    with Untouched(tmp_path) as u:  # (lut check reads through the same store.read)
        p = cli_under_cap(["lut", "info", path, "--json"], gib=1.5)
    one_error_line_proc(p, str(path), "16384x8192", "over the limit")
    assert p.stdout == ""
    u.assert_unchanged()


def test_rays_as_a_group_is_one_line(table, tmp_path):
    _replace_rays(table, lambda g: g.create_group("rays"))
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays must be a dataset, got a group")


@pytest.mark.parametrize("shape, dtype, words", [
    ((32, 64, 3), "f8", "float64"),
    ((32, 64, 2), "f4", "(32, 64, 2)"),
    ((32, 64, 3), ">f4", ">f4"),
    ((4096, 4096, 3), "f4", "(4096, 4096, 3)"),  # a declared shape that is not the size attribute's
])
def test_wrong_dtype_or_shape_is_one_line(table, tmp_path, shape, dtype, words):
    _replace_rays(table, lambda g: g.create_dataset("rays", shape, dtype, chunks=True))  # never written: tiny
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays must be float32 (32, 64, 3)", words)


def test_chunks_larger_than_the_dataset_are_refused(table, tmp_path):
    """An extendable dataset may declare chunks beyond its shape: one chunk would be read whole (4 GB)."""
    _replace_rays(table, lambda g: g.create_dataset("rays", (32, 64, 3), "f4", maxshape=(None, None, 3),
                                                    chunks=(8192, 8192, 3)))
    _refused_by_info_and_check(tmp_path, table, "scale_0/rays declares chunks", "larger than the dataset")


def test_too_many_members_and_oversized_attributes_are_refused(table, tmp_path):
    with h5py.File(table, "a") as f:
        f.attrs["size"] = np.zeros(5000, np.int64)
    _refused_by_info_and_check(tmp_path, table, "attribute 'size' holds 5000 elements")
    with h5py.File(table, "a") as f:
        f.attrs["size"] = np.array([64, 32])
        calib = f.attrs["calibration"]
        f.attrs["calibration"] = calib + "#" * (2 << 20)  # 2 MB of YAML comment: never handed to the parser
    _refused_by_info_and_check(tmp_path, table, "attribute 'calibration' holds", "over 1048576")
    with h5py.File(table, "a") as f:
        f.attrs["calibration"] = calib
        g = f.create_group("extra")
        for i in range(1001):
            g.create_group(str(i))
    _refused_by_info_and_check(tmp_path, table, "more than 1000 members")


@pytest.mark.slow  # a child process under an address-space cap: ~4-10 s
def test_a_table_file_that_is_not_a_regular_file_is_refused_without_opening(tmp_path):
    fifo = tmp_path / "t.h5"
    os.mkfifo(fifo)
    with Untouched(tmp_path) as u:
        p = cli_under_cap(["lut", "info", fifo], timeout=60)
    one_error_line_proc(p, str(fifo), "must be a regular file")
    u.assert_unchanged()


def test_bake_refuses_a_size_over_the_table_limit(tmp_path, monkeypatch):
    """8192x4096 fits MAX_SIDE but not MAX_TABLE_PIXELS: refused before the memory estimate, nothing written
    (urdn never bakes a table that it would refuse to read)."""
    monkeypatch.chdir(tmp_path)
    calib = tmp_path / "c.yaml"
    calib.write_text(_camera().to_yaml())
    with Untouched(tmp_path) as u:
        r = invoke("lut", "bake", "--calib", calib, "--size", "8192x4096", "--scales", "1", "--out", "big.h5")
    one_error_line(r, "--size", "8192x4096", "over the limit of 16777216")
    u.assert_unchanged()


def test_training_refuses_to_bake_a_table_over_the_limit(tmp_path):
    """Training's own bake (``get_or_bake``) has the same bound: one line before any memory is taken."""
    from urdn_cli.errors import UserError

    with Untouched(tmp_path) as u, pytest.raises(UserError, match=r"^training size: 8192x4096 is 33554432 pixels"):
        lut.get_or_bake(_camera(), (8192, 4096), scales=1, folder=tmp_path / "luts")
    u.assert_unchanged()


# ----- training given a hostile table as data.lut -----

@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A tiny synthetic KITTI drive (2 sequences of 3 frames at 96x32) and a valid table of its camera."""
    from urdn_cli.calib import read_camera
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize

    root = tmp_path_factory.mktemp("hostile_train") / "kitti"
    synthesize(SynthOptions(out=root, camera="kitti", size=(96, 32), sequences=2, frames=3, seed=4,
                            lidar_azimuth_step=2.0))
    cam = read_camera(root / "2011_09_26" / "calib_cam_to_cam.txt", camera="02")
    table = lut.save(lut.bake(cam, (96, 32), scales=1), root.parent / "good.h5")
    return root, table


def _train(data, table, run):
    return invoke("train", "--preset", "tiny", "--data", data, "--run-dir", run, "--set", "data.size=96x32",
                  "--set", "optim.batch_size=1", "--set", "optim.max_steps=2", "--set", f'data.lut="{table}"')


@pytest.mark.slow  # a synthetic drive (setup ~2 s) and two refused trainings
def test_training_refuses_hostile_tables(dataset, tmp_path, monkeypatch):
    """External storage (valid rays in another file), NaN rays at pixels marked invalid (before: exit 139,
    a segfault in grid_sample's backward) and a FIFO: one line, exit 2, no run folder, the dataset untouched."""
    data, good = dataset
    monkeypatch.chdir(tmp_path)
    ext = tmp_path / "ext.h5"
    shutil.copyfile(good, ext)
    with h5py.File(good) as f:
        rays = f["scale_0/rays"][()]
    raw = tmp_path / "raw.bin"
    raw.write_bytes(rays.tobytes())
    _replace_rays(ext, lambda g: g.create_dataset("rays", rays.shape, "f4", external=[(str(raw), 0, rays.nbytes)]))
    nan = tmp_path / "nan.h5"
    shutil.copyfile(good, nan)
    with h5py.File(nan, "a") as f:
        valid, r = f["scale_0/valid"][()], f["scale_0/rays"][()]
        valid[:, :4], r[:, :4] = False, np.nan
        f["scale_0/valid"][...], f["scale_0/rays"][...] = valid, r
    fifo = tmp_path / "fifo.h5"
    os.mkfifo(fifo)
    for table, words in ((ext, ("cannot be used", "external raw storage", "raw.bin")),
                         (nan, ("0 valid pixel(s) whose ray is not finite and 128 marked invalid",))):
        with Untouched(tmp_path, data) as u:
            r = _train(data, table, tmp_path / "run")
        one_error_line(r, str(table), *words)
        u.assert_unchanged()
    with Untouched(tmp_path, data) as u:  # a FIFO as data.lut: in a child, so that a regression times out
        p = cli_under_cap(["train", "--preset", "tiny", "--data", data, "--run-dir", tmp_path / "run", "--set",
                           "data.size=96x32", "--set", f'data.lut="{fifo}"'], gib=4.0, timeout=120, cwd=tmp_path)
    one_error_line_proc(p, str(fifo), "cannot be used", "must be a regular file")
    u.assert_unchanged()
