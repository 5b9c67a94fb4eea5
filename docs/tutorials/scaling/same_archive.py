"""Checks that two run folders hold the same archive, elite for elite.

python same_archive.py runs/local runs/ray2
"""

from __future__ import annotations

import sys

import numpy as np


def fields(path: str) -> dict[str, np.ndarray]:
    with np.load(f"{path}/archive.npz", allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files if k.startswith("field/")}
    order = np.lexsort(arrays["field/measures"].T)
    return {k: v[order] for k, v in arrays.items()}


def main(a: str, b: str) -> None:
    first, second = fields(a), fields(b)
    for name in first:
        if not np.array_equal(first[name], second[name]):
            sys.exit(f"{a} and {b} differ in {name}")
    print(f"{a} and {b}: the same {len(first['field/objective'])} elites")


if __name__ == "__main__":
    main(*sys.argv[1:3])
