"""Locates what the tests compare against: the layout description generated from the Rust
types (never a copy) and the wbc binaries.

* ``WBC_LAYOUT_JSON``: a file written by
  ``cargo run -p wbc-ipc --example layout -- --json``; without it the tests run that
  command themselves from the repository this package lives in.
* ``WBC_BIN_DIR``: where ``wbc-plant`` and ``wbc-controller`` are (default
  ``target/ci`` of the repository, built with
  ``cargo build --profile ci -p wbc-plant -p wbc-controller``).
"""

import json
import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def rust_layout():
    path = os.environ.get("WBC_LAYOUT_JSON")
    if path:
        return json.loads(pathlib.Path(path).read_text())
    if shutil.which("cargo") is None or not (REPO / "Cargo.toml").exists():
        pytest.skip("no WBC_LAYOUT_JSON and no cargo workspace to generate the Rust layout description from")
    out = subprocess.run(
        ["cargo", "run", "--quiet", "--profile", "ci", "-p", "wbc-ipc", "--example", "layout", "--", "--json"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout)


@pytest.fixture(scope="session")
def wbc_bin():
    directory = pathlib.Path(os.environ.get("WBC_BIN_DIR", REPO / "target" / "ci"))
    missing = [b for b in ("wbc-plant", "wbc-controller") if not (directory / b).is_file()]
    if missing:
        pytest.skip(
            f"{', '.join(missing)} not in {directory}: "
            "build with `cargo build --profile ci -p wbc-plant -p wbc-controller` or set WBC_BIN_DIR"
        )
    return directory


@pytest.fixture(scope="session")
def controller_config():
    path = pathlib.Path(os.environ.get("WBC_CONTROLLER_CONFIG", REPO / "config" / "controller.toml"))
    if not path.is_file():
        pytest.skip(f"no controller configuration at {path} (set WBC_CONTROLLER_CONFIG)")
    return path
