"""Shared fixtures: the repository root and the CLI binary to compare with.

The CLI is `$ARMCTL`, else `target/release/armctl` of this repository
(`cargo build --release -p armctl-cli`). A missing binary fails the tests
that need it: it is never a reason to skip them.
"""

import csv
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def cli() -> str:
    path = os.environ.get("ARMCTL") or str(ROOT / "target" / "release" / "armctl")
    if not Path(path).is_file():
        pytest.fail(f"the armctl CLI is not at {path}: cargo build --release -p armctl-cli, or set ARMCTL")
    return path


def run_cli(cli, *args, check=True):
    """Runs the CLI; returns the CompletedProcess (text)."""
    p = subprocess.run([cli, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"armctl {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}")
    return p


def read_csv_columns(path):
    """A CSV file as column name -> list of strings, in file order."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return header, {name: [r[i] for r in body] for i, name in enumerate(header)}


def float_column(cells):
    return np.array([float(c) for c in cells], dtype=np.float64)


def assert_same_bits(a, b, what):
    """Equal arrays, NaN where the other has NaN, and the same bits elsewhere."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, f"{what}: shapes {a.shape} and {b.shape}"
    same = (a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))
    if not same.all():
        k = int(np.argmin(same))
        raise AssertionError(f"{what}: row {k} differs: {a[k]!r} != {b[k]!r} ({(~same).sum()} rows differ)")


def read_json(path):
    with open(path) as f:
        return json.load(f)
