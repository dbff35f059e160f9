"""Start-up time of ``urdn --help`` against a bare typer app's ``--help`` (``python benchmarks/bench_cli_startup.py``).

Both are fresh ``python -c`` subprocesses (the interpreter, site and typer's start-up are in both), run
alternately so that a change in the machine's load hits both; ``urdn`` runs as the console script does
(``urdn_cli.cli.main:main``). The baseline is a typer app with one command and the same settings as
urdn's root. Prints each side's median wall time and the ratio's median with its spread (min..max of
the per-pair ratios); the goal (issue 17) is within 1.3x. Also says which heavy modules (numpy, torch,
cv2, scipy, h5py) ``--help`` loaded: none is the design (commands import them when they run).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

URDN = "import sys; sys.argv = ['urdn', '--help']; from urdn_cli.cli.main import main; main()"
BARE = """
import sys, typer
app = typer.Typer(name="bare", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)
@app.callback()
def _root() -> None:
    "A bare app."
@app.command()
def hello(name: str = typer.Option("x", help="A name.")) -> None:
    "Say hello."
sys.argv = ["bare", "--help"]
app()
"""
HEAVY = """
import sys
sys.argv = ['urdn', '--help']
from urdn_cli.cli.main import app
try:
    app()
except SystemExit:
    pass
print('HEAVY:' + ','.join(m for m in ('numpy', 'torch', 'cv2', 'scipy', 'h5py') if m in sys.modules))
"""


def wall(code: str) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    wall(URDN), wall(BARE)  # warm the file cache
    urdn, bare = [], []
    for _ in range(args.repeats):
        bare.append(wall(BARE))
        urdn.append(wall(URDN))
    ratios = [u / b for u, b in zip(urdn, bare, strict=True)]
    out = subprocess.run([sys.executable, "-c", HEAVY], check=True, capture_output=True, text=True).stdout
    heavy = out.rsplit("HEAVY:", 1)[1].strip()
    print(f"bare typer --help: median {statistics.median(bare) * 1e3:.0f} ms")
    print(f"urdn --help:       median {statistics.median(urdn) * 1e3:.0f} ms")
    print(f"ratio urdn/bare: median {statistics.median(ratios):.2f}x (spread {min(ratios):.2f}..{max(ratios):.2f}, "
          f"{args.repeats} interleaved pairs; goal <= 1.3x)")
    print(f"heavy modules loaded by urdn --help: {heavy or 'none'}")


if __name__ == "__main__":
    main()
