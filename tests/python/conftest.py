"""Shared fixtures of the Python interop tests.

The tests use the FMUs exactly as packaged (target/fmu/*.fmu) and the built-in Rust master
(target/release/maglev). Both come from the README's test command ``bash scripts/test.sh``,
or from the packaging step alone:

    cargo run --release --bin maglev -- fmu

which builds everything in release mode and packages the FMUs. The tests never build
anything themselves, so that they test the artifacts a user would ship.
"""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]

# The README's test command (builds, packages and runs every test), and the packaging step alone.
TEST_COMMAND = f"cd {REPO_ROOT} && bash scripts/test.sh"
BUILD_COMMAND = f"cd {REPO_ROOT} && cargo run --release --bin maglev -- fmu"

FMU_NAMES = ("MaglevPlant", "LevitationController", "GuidewayBeam")


def target_dir() -> pathlib.Path:
    """The cargo target directory (honours CARGO_TARGET_DIR, like crates/maglev-cli/src/package.rs)."""
    t = os.environ.get("CARGO_TARGET_DIR")
    if t:
        p = pathlib.Path(t)
        return p if p.is_absolute() else REPO_ROOT / p
    return REPO_ROOT / "target"


def _missing(what: str, path: pathlib.Path) -> str:
    return (
        f"{what} is missing: {path}\n"
        f"Run the README test command, which builds and packages the FMUs and runs all tests:\n"
        f"    {TEST_COMMAND}\n"
        f"or package them only and rerun these tests:\n"
        f"    {BUILD_COMMAND}\n"
        f"    cd {REPO_ROOT} && .venv/bin/python -m pytest -q tests/python"
    )


@pytest.fixture(scope="session")
def repo_root() -> pathlib.Path:
    assert (REPO_ROOT / "Cargo.toml").is_file(), f"{REPO_ROOT} does not look like the repository root (no Cargo.toml)"
    return REPO_ROOT


@pytest.fixture(scope="session")
def fmu_dir() -> pathlib.Path:
    d = target_dir() / "fmu"
    if not d.is_dir():
        pytest.fail(_missing("The FMU directory", d), pytrace=False)
    return d


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir) -> dict[str, pathlib.Path]:
    """{model identifier: path} of the FMUs the project packages."""
    paths = {}
    for name in FMU_NAMES:
        p = fmu_dir / f"{name}.fmu"
        if not p.is_file():
            pytest.fail(_missing(f"{name}.fmu", p), pytrace=False)
        paths[name] = p
    return paths


@pytest.fixture(scope="session")
def all_fmus(fmu_dir, fmu_paths) -> list[pathlib.Path]:
    """Every .fmu in target/fmu (at least the ones the project packages)."""
    return sorted(fmu_dir.glob("*.fmu"))


@pytest.fixture(scope="session")
def plant_fmu(fmu_paths) -> pathlib.Path:
    return fmu_paths["MaglevPlant"]


@pytest.fixture(scope="session")
def controller_fmu(fmu_paths) -> pathlib.Path:
    return fmu_paths["LevitationController"]


@pytest.fixture(scope="session")
def beam_fmu(fmu_paths) -> pathlib.Path:
    return fmu_paths["GuidewayBeam"]


@pytest.fixture(scope="session")
def fe_beam_fmu(tmp_path_factory) -> pathlib.Path:
    """tests/python/fe_beam/fe_beam.py exported with pythonfmu (a tool this project does not
    own) into a temporary directory, once per session."""
    import sys

    out = tmp_path_factory.mktemp("fe-beam")
    script = REPO_ROOT / "tests" / "python" / "fe_beam" / "fe_beam.py"
    r = subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    fmu = out / "FEBeam.fmu"
    assert r.returncode == 0 and fmu.is_file(), f"pythonfmu build failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return fmu


@pytest.fixture(scope="session")
def opensees_girder_fmu(tmp_path_factory) -> pathlib.Path:
    """tests/python/opensees_girder/opensees_girder.py (an OpenSees girder) exported with
    pythonfmu into a temporary directory, once per session."""
    import sys

    out = tmp_path_factory.mktemp("opensees-girder")
    script = REPO_ROOT / "tests" / "python" / "opensees_girder" / "opensees_girder.py"
    r = subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    fmu = out / "OpenSeesGirder.fmu"
    assert r.returncode == 0 and fmu.is_file(), f"pythonfmu build failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return fmu


@pytest.fixture(scope="session")
def maglev_bin() -> pathlib.Path:
    p = target_dir() / "release" / "maglev"
    if not (p.is_file() and os.access(p, os.X_OK)):
        pytest.fail(_missing("The maglev binary", p), pytrace=False)
    return p


@pytest.fixture(scope="session")
def builtin_master_csv(maglev_bin, fmu_paths, tmp_path_factory):
    """Run a scenario through the built-in Rust master once per session; returns the CSV path.

    Usage: ``builtin_master_csv("lift-rigid")``.
    """
    out = tmp_path_factory.mktemp("builtin-master")
    cache: dict[str, pathlib.Path] = {}

    def run(scenario: str) -> pathlib.Path:
        if scenario not in cache:
            env = dict(os.environ)
            r = subprocess.run(
                [str(maglev_bin), "simulate", scenario, "--out", str(out), "--no-build"],
                cwd=REPO_ROOT,
                env=env,
                capture_output=True,
                text=True,
                timeout=120,
            )
            csv = out / f"{scenario}.csv"
            assert r.returncode == 0, f"maglev simulate {scenario} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
            assert csv.is_file(), f"maglev simulate {scenario} wrote no {csv}:\n{r.stdout}\n{r.stderr}"
            cache[scenario] = csv
        return cache[scenario]

    return run
