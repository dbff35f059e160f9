"""The package's structure: one place for each piece of logic, and layers that do not reach up."""

from __future__ import annotations

import pytest

from urdn_cli.errors import UserError


@pytest.mark.parametrize("text, problem", [
    ("608x224", None), ("608X224", None), ("16384x1", None),
    ("608by224", "must be WxH"), ("608x", "must be WxH"), ("0x10", "must be positive"),
    ("16385x32", "outside the limit of 1..16384"),
])
def test_one_wxh_parser_for_options_config_and_limits(text, problem):
    """``--size`` options (cli.common), ``data.size`` (train.config) and limits share one parser: same
    answers, same problem named; the config adds its multiples-of-32 rule on top."""
    from urdn_cli.cli.common import parse_size as option
    from urdn_cli.limits import parse_size
    from urdn_cli.train.config import ConfigError
    from urdn_cli.train.config import parse_size as config

    if problem is None:
        w, h = (int(v) for v in text.lower().split("x"))
        assert parse_size(text) == option(text) == (w, h)
        return
    for fn, what in ((option, "--size"), (config, "data.size")):
        with pytest.raises(UserError, match=problem) as e:
            fn(text)
        assert str(e.value).startswith(what)
    with pytest.raises(ConfigError, match="or auto"):
        config("608by224")
    with pytest.raises(ConfigError, match="multiples of 32"):
        config("100x64")
