"""The one module where gymnasium 0.29 and 1.x differ: its answers on this stack, and imitation's install line."""

import importlib.metadata
import subprocess
import sys

import gymnasium as gym
import pytest
import tomllib
from runs import ROOT

from seqreach_gym import compat
from seqreach_gym.errors import MissingDependencyError


def test_the_stack_is_read_from_the_installed_gymnasium():
    assert compat.GYMNASIUM_1 == gym.__version__.startswith("1.")
    assert compat.PLUGIN_HOOK == (not compat.GYMNASIUM_1)
    assert compat.stack() == f"gymnasium {gym.__version__}"


@pytest.mark.parametrize("gymnasium_1", [False, True])
def test_a_missing_imitation_names_the_install_line_of_its_stack(monkeypatch, gymnasium_1):
    real = importlib.metadata.version

    def version(package):
        if package == "imitation":
            raise importlib.metadata.PackageNotFoundError(package)
        return real(package)

    monkeypatch.setattr(compat.importlib.metadata, "version", version)
    monkeypatch.setattr(compat, "GYMNASIUM_1", gymnasium_1)
    with pytest.raises(MissingDependencyError, match="need imitation, which is not installed") as caught:
        compat.require_imitation()
    wanted = 'pip install --no-deps "imitation==1.0.0"' if gymnasium_1 else 'pip install "seqreach-gym[imitation]"'
    assert wanted in str(caught.value)
    assert isinstance(caught.value, ImportError)


def test_behavior_cloning_without_imitation_is_one_typed_error():
    """Every module that needs imitation takes it from policies._imitation, so its absence surfaces there, once."""
    code = (
        "import importlib.metadata as m, sys\n"
        "real = m.version\n"
        "def version(p):\n"
        "    if p == 'imitation': raise m.PackageNotFoundError(p)\n"
        "    return real(p)\n"
        "m.version = version\n"
        "sys.modules['imitation'] = None\n"
        "from seqreach_gym.errors import MissingDependencyError\n"
        "for name in ('policies.bc', 'policies.demos'):\n"
        "    try:\n"
        "        __import__(name)\n"
        "    except MissingDependencyError as e:\n"
        "        print('typed', name)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split("\n")[:2] == ["typed policies.bc", "typed policies.demos"]


def test_no_module_but_the_gateway_imports_imitation():
    offenders = [
        str(path.relative_to(ROOT))
        for layer in ("seqreach_gym", "wrappers", "policies", "benchmarks")
        for path in (ROOT / layer).rglob("*.py")
        if path.name != "_imitation.py"
        and any(
            line.lstrip().startswith(("from imitation", "import imitation")) for line in path.read_text().splitlines()
        )
    ]
    assert offenders == []


def test_the_extras_name_the_release_compat_installs():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert extras["imitation"] == [f"imitation=={compat.IMITATION_VERSION}"]
    assert not any(
        d.startswith("imitation")
        for d in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    )
