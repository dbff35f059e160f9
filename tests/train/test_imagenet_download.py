"""``model.pretrained = imagenet`` downloads torchvision's ResNet file into torch's hub cache with
``torch.hub.load_state_dict_from_url`` (issue 28), served here from a local ``file://`` folder: the hash
in the name is checked (a wrong file leaves nothing), a cached file is not fetched again, and an
unreachable source is one line saying where to put the file."""

from __future__ import annotations

import hashlib

import pytest
import torch

from tests.train.test_pretrained import plain_resnet_state_dict
from urdn_cli.errors import UserError
from urdn_cli.nets import ResnetEncoder, load_pretrained
from urdn_cli.nets.encoder import check_pretrained, pretrained_files
from urdn_cli.nets.imagenet import ENV_URL, IMAGENET_FILES, fetch


@pytest.fixture
def hub(tmp_path, monkeypatch):
    d = tmp_path / "hub"
    old = torch.hub.get_dir()
    torch.hub.set_dir(str(d))
    yield d
    torch.hub.set_dir(old)


def _served(tmp_path, monkeypatch, sd: dict, name: str | None = None) -> str:
    """``sd`` saved in a served folder as ``resnet18-<its sha256 prefix>.pth`` (or ``name``), that name
    made the ResNet-18 file urdn asks for, and ``$URDN_IMAGENET_URL`` pointing at the folder."""
    served = tmp_path / "served"
    served.mkdir(exist_ok=True)
    tmp = served / "x.pth"
    torch.save(sd, tmp)
    name = name or f"resnet18-{hashlib.sha256(tmp.read_bytes()).hexdigest()[:8]}.pth"
    tmp.rename(served / name)
    monkeypatch.setitem(IMAGENET_FILES, 18, (name,))
    monkeypatch.setenv(ENV_URL, served.as_uri())
    return name


@pytest.mark.slow  # a ResNet-18 file written, downloaded and read three times: 2.3 s on the busy machine
def test_downloads_into_the_hub_cache_with_its_hash_checked(tmp_path, monkeypatch, hub):
    sd = plain_resnet_state_dict(18, seed=3)
    name = _served(tmp_path, monkeypatch, sd)
    depth_w, pose_w = pretrained_files("imagenet", "auto", 18)
    assert depth_w == pose_w == hub / "checkpoints" / name
    enc = load_pretrained(ResnetEncoder(18), "imagenet")
    assert torch.equal(enc.layer2[1].conv2.weight, sd["layer2.1.conv2.weight"])
    # cached: the source may go away
    (tmp_path / "served" / name).unlink()
    assert fetch(18) == hub / "checkpoints" / name
    check_pretrained("imagenet", "auto", 18)


def test_a_file_that_fails_its_hash_leaves_nothing(tmp_path, monkeypatch, hub):
    _served(tmp_path, monkeypatch, plain_resnet_state_dict(18, seed=4), name="resnet18-f37072fd.pth")
    with pytest.raises(UserError) as e:
        fetch(18)
    msg = str(e.value)
    assert "\n" not in msg and "does not start with f37072fd" in msg and "nothing was kept" in msg
    assert not list((hub / "checkpoints").iterdir())


def test_offline_says_where_to_put_the_file(tmp_path, monkeypatch, hub):
    monkeypatch.setenv(ENV_URL, (tmp_path / "nowhere").as_uri())
    with pytest.raises(UserError) as e:
        pretrained_files("imagenet", "auto", 34)
    msg = str(e.value)
    assert "\n" not in msg and "cannot be downloaded" in msg
    assert "https://download.pytorch.org/models/resnet34-b627a593.pth" in msg
    assert str(hub / "checkpoints" / "resnet34-b627a593.pth") in msg
