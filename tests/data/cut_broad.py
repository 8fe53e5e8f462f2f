"""Writes tests/data/broad: a few seconds cut from three BROAD trials, in BROAD's own HDF5 layout.

Run from the repository root with the full dataset: ``python tests/data/cut_broad.py BROAD_DIR``.
Each cut starts CUTS[name][0] samples before the trial's movement phase begins (rest first, so the
filters initialise as they do on the full trial) and is CUTS[name][1] samples long.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np

OUT = Path(__file__).resolve().parent / "broad"
# name: (samples of rest before the movement phase, samples in all); 2000/7 samples per second
CUTS = {
    "02_undisturbed_slow_rotation_B": (1000, 4000),  # slow rotation, ~14 s
    "16_undisturbed_fast_translation_B": (400, 1600),  # fast translation, ~5.6 s
    "32_disturbed_attached_magnet_1cm": (800, 2400),  # magnet attached to the sensor, ~8.4 s
}


def cut(src: Path, dst: Path, before: int, n: int) -> None:
    with h5py.File(src, "r") as f:
        start = max(int(np.argmax(f["movement"][()])) - before, 0)
        fields = {k: f[k][start : start + n] for k in f}
        attrs = dict(f.attrs)
    attrs["info"] = (
        f"{attrs['info']}\n\nCut for the broadbench tests: samples {start}..{start + n - 1} of the original trial."
    )
    with h5py.File(dst, "w") as f:
        for k, v in fields.items():
            f.create_dataset(k, data=v, compression="gzip", compression_opts=9)
        f.attrs.update(attrs)


def main(broad: Path) -> None:
    index = next(p for p in (broad / "trials.json", broad / "data_hdf5" / "trials.json") if p.is_file())
    (OUT / "data_hdf5").mkdir(parents=True, exist_ok=True)
    shutil.copy(index, OUT / "trials.json")
    json.loads((OUT / "trials.json").read_text())  # a readable copy
    for name, (before, n) in CUTS.items():
        cut(broad / "data_hdf5" / f"{name}.hdf5", OUT / "data_hdf5" / f"{name}.hdf5", before, n)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
