"""Shared test fixtures."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover
    threadpool_limits = None

# a folder holding a finished ``ipmc reproduce --quick`` of this tree, checked instead of
# running it again (``.ci/run`` points it at the README main job's output)
QUICK_REPORT_ENV = "IPMC_TEST_QUICK_REPORT"
SRC = Path(__file__).resolve().parents[1] / "src" / "ipmc"


@pytest.fixture(scope="module")
def one_blas_thread():
    """Run a module's tests with one BLAS thread.

    Small dense factorisations (subspace identification) are much slower multi-threaded on
    a loaded 2-core machine; results do not depend on it.
    """
    if threadpool_limits is None:
        yield
    else:
        with threadpool_limits(1):
            yield


def _given_quick_report(folder: Path) -> Path:
    """The folder named by ``IPMC_TEST_QUICK_REPORT``, refused unless it is a complete quick
    run of this source tree (same version, written after the newest source file)."""
    import ipmc

    summary = folder / "summary.json"
    if not summary.is_file() or not (folder / "run.json").is_file():
        pytest.fail(f"{QUICK_REPORT_ENV}={folder}: no summary.json and run.json there", False)
    doc = json.loads(summary.read_text(encoding="utf-8"))
    if doc.get("quick") is not True or doc.get("ipmc_version") != ipmc.__version__:
        pytest.fail(
            f"{QUICK_REPORT_ENV}={folder}: not a quick run of ipmc {ipmc.__version__}", False
        )
    newest = max(p.stat().st_mtime for p in SRC.rglob("*.py"))
    if summary.stat().st_mtime < newest:
        pytest.fail(f"{QUICK_REPORT_ENV}={folder}: older than the source tree", False)
    return folder


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory) -> Path:
    """Output folder of one ``ipmc reproduce --quick`` (a minute or two), shared by every
    test that checks a figure of the default run."""
    given = os.environ.get(QUICK_REPORT_ENV)
    if given:
        return _given_quick_report(Path(given))
    out = tmp_path_factory.mktemp("ipmc-out")
    proc = subprocess.run(
        [sys.executable, "-m", "ipmc", "reproduce", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out


@pytest.fixture(scope="session")
def quick_record(quick_report):
    """``quick_record("fig8_16")``: that figure's record in the shared quick run."""
    from ipmc.figures.registry import RECORD_SUFFIX, FigureRecord

    def load(fig_id: str) -> FigureRecord:
        path = quick_report / f"{fig_id}{RECORD_SUFFIX}"
        return FigureRecord.from_json(fig_id, json.loads(path.read_text(encoding="utf-8")))

    return load
