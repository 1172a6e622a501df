"""Test set-up: the offline Menagerie copy beside the checkout, headless rendering."""

import os
from pathlib import Path

import pytest

_SHARED_MENAGERIE = Path(__file__).resolve().parents[1].parent / "shared" / "menagerie"
if "MENAGERIE_ROOT" not in os.environ and _SHARED_MENAGERIE.is_dir():
    os.environ["MENAGERIE_ROOT"] = str(_SHARED_MENAGERIE)
os.environ.setdefault("MUJOCO_GL", "egl")

# The tests compute on the benchmark's math path (policies.compute): its variables are set here, before any test's
# torch computes, and reach every subprocess a test starts; the session fixture then checks that the pin holds. It
# also runs torch on one thread per process, so pytest-xdist's workers do not oversubscribe the cores. A user's own
# SEQREACH_MATH (native, say) wins.
from policies.compute import export_math  # noqa: E402 (no torch: policies loads lazily)

export_math()


@pytest.fixture(autouse=True, scope="session")
def _math_pinned():
    from policies.compute import pin_math

    pin_math()
    yield


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_the_session_tmp(tmp_path_factory):
    """SB3's learn() without a logger makes an SB3-<time> folder in /tmp; keep the tests' inside pytest's tmp."""
    if "SB3_LOGDIR" not in os.environ:
        os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3-logs"))
    yield
