"""Write the example inputs of README's "Fitting a new cell": tiny files of the synthetic reference cell.

    .venv/bin/python scripts/example_cell_files.py [-o cell_example]     # 2-7 s on 2 loaded cores

Writes, with ``write_cycles`` of ``test/tiny_cells.py`` (pulsed 4 A
discharges from full to about 10 % SOC, 1 s samples, 2 mV / 10 mA / 0.2 degC noise, a
``soc_true`` column):

- ``train/cell_0c.csv.gz``: three cycles at 0 degC ambient (seed 2),
- ``train/cell_25c.csv.gz``: three cycles at 25 degC (seed 1),
- ``val_25c.csv``: one cycle at 25 degC (seed 3),
- ``val_10c.csv``: one cycle at 10 degC (seed 4),

the files whose fits README shows. Then, in that folder, run the README's ``dosoc identify``,
``dosoc train qr`` and ``dosoc train residual`` commands as written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

from tiny_cells import write_cycles  # noqa: E402

#: name -> (ambient degC, cycles, seed)
FILES = {
    "train/cell_0c.csv.gz": (0.0, 3, 2),
    "train/cell_25c.csv.gz": (25.0, 3, 1),
    "val_25c.csv": (25.0, 1, 3),
    "val_10c.csv": (10.0, 1, 4),
}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--out-dir", type=Path, default=Path("cell_example"), help="folder to write")
    args = p.parse_args(argv)
    for name, (ambient_c, cycles, seed) in FILES.items():
        path = args.out_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        write_cycles(path, ambient_c, cycles=cycles, seed=seed)
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
