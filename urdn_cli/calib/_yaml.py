"""YAML as calibration files hold it, loaded safely.

One loader serves every YAML format: native, Kalibr, ROS camera_info, CamOdoCal and VINS, ORB-SLAM3,
and OpenCV FileStorage. It is PyYAML's safe loader, plus:

- OpenCV's ``%YAML:1.0`` first line is dropped. It is not a YAML 1.1 directive, and PyYAML refuses it;
- ``!!opencv-matrix`` mappings load as plain mappings: rows, cols, dt, data;
- YAML 1.2 numbers: ``1e-5``, without a dot, is a float, as OpenCV and every C++ reader take it. A
  quoted ``'88.2'`` stays a string, and the strict number checks refuse it;
- an expansion budget: anchors and aliases that expand past ``MAX_NODES`` nodes are refused before
  anything walks the data. A "billion laughs" file is 1 KB. Nesting deeper than ``MAX_DEPTH`` is too.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from ..errors import UserError

#: the most nodes a calibration file may expand to (aliases counted at every use)
MAX_NODES = 200_000
MAX_DEPTH = 64
_FLOAT12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$")


class _Loader(yaml.SafeLoader):
    """Safe loader with OpenCV's matrix tag and YAML 1.2 floats."""


def _opencv_matrix(loader: yaml.SafeLoader, node: yaml.Node) -> dict:
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(None, None, "!!opencv-matrix must be a mapping", node.start_mark)
    return loader.construct_mapping(node, deep=True)


for _tag in ("tag:yaml.org,2002:opencv-matrix", "tag:yaml.org,2002:opencv-nd-matrix"):
    _Loader.add_constructor(_tag, _opencv_matrix)
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"),
                              list("-+0123456789"))


def _check_budget(node: yaml.Node, path: Path | str | None) -> None:
    """Refuse a node graph that expands past MAX_NODES or MAX_DEPTH. Each alias counts every time."""
    memo: dict[int, int] = {}

    def size(n: yaml.Node, depth: int) -> int:
        if depth > MAX_DEPTH:
            raise UserError(f"YAML nested deeper than {MAX_DEPTH} levels: not a calibration file", path)
        key = id(n)
        if key in memo:
            return memo[key]
        memo[key] = MAX_NODES + 1  # a node that contains itself expands without end
        if isinstance(n, yaml.SequenceNode):
            total = 1 + sum(size(c, depth + 1) for c in n.value)
        elif isinstance(n, yaml.MappingNode):
            total = 1 + sum(size(k, depth + 1) + size(v, depth + 1) for k, v in n.value)
        else:
            total = 1
        total = min(total, MAX_NODES + 1)
        memo[key] = total
        return total

    if size(node, 0) > MAX_NODES:
        raise UserError(f"YAML anchors and aliases expand past {MAX_NODES} nodes: refused (not a calibration "
                        "file)", path)


def strip_opencv_header(text: str) -> str:
    """``text`` without OpenCV's ``%YAML:1.0`` or ``%YAML 1.0`` first line."""
    head = text.lstrip("\ufeff")
    first, _, rest = head.partition("\n")
    if first.strip().startswith("%YAML"):
        return rest
    return head


def is_float12(s: str) -> bool:
    """Whether ``s`` spells a number in YAML 1.2, as OpenCV reads it."""
    return bool(_FLOAT12.match(s.strip()))


def safe_load(text: str, path: Path | str | None = None) -> Any:
    """The YAML document in ``text``, OpenCV header and tags allowed.

    UserError, one line, on bad YAML, on a stream of several documents, or on input past the expansion budget.
    """
    body = strip_opencv_header(text)
    try:
        loader = _Loader(body)  # the reader refuses control characters here already
    except yaml.YAMLError as e:
        raise UserError(f"not valid YAML: {_yaml_msg(e)}", path) from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_budget(node, path)
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        raise UserError(f"not valid YAML: {_yaml_msg(e)}", path) from None
    except ValueError as e:  # an integer of more than 4300 digits (Python's int-string limit)
        from ..numeric import int_limit

        if int_limit(e) is None:
            raise
        raise UserError(int_limit(e), path) from None
    except RecursionError:
        raise UserError(f"YAML nested deeper than {MAX_DEPTH} levels: not a calibration file", path) from None
    finally:
        loader.dispose()


def _yaml_msg(e: yaml.YAMLError) -> str:
    problem = getattr(e, "problem", None) or str(e).splitlines()[0]
    mark = getattr(e, "problem_mark", None)
    where = f" at line {mark.line + 1}" if mark is not None else ""
    return " ".join(f"{problem}{where}".split())


def load_mapping(text: str, path, what: str) -> dict:
    """``load``, and UserError ``not <what> mapping`` naming the file unless the document is a mapping.

    ``what`` comes with its article, e.g. "a ROS camera_info".
    """
    from ..errors import UserError

    data = safe_load(text, path)
    if not isinstance(data, dict):
        raise UserError(f"not {what} mapping", path)
    return data
