"""The math pin (issue 48): one code path for torch on every host, checked against references from this and another
host; where it must be set; provenance in every cell; mixed provenance said in the report's first lines."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "math_reference.json"
SHARED_REFERENCE = ROOT.parent / "shared" / "reference"
MATH = ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "SEQREACH_MATH")


def _python(code: str, **env) -> subprocess.CompletedProcess:
    """``code`` in a fresh process whose math variables are only those given."""
    base = {k: v for k, v in os.environ.items() if k not in MATH}
    return subprocess.run(
        [sys.executable, "-c", code], env={**base, **env}, capture_output=True, text=True, timeout=300, cwd=ROOT
    )


def test_the_pinned_math_reproduces_the_committed_fingerprints():
    """Four tiny trainings (three views, K = 1 and 2, three arms, the BC and GRU engines) give the committed
    weights, bit for bit, and the same episodes: it fails on any host whose pinned math differs."""
    from benchmarks.fingerprint import CASES, fingerprint
    from policies.compute import math_state

    assert math_state()["canary_matches"], "conftest pins the tests' math"
    reference = json.loads(REFERENCE.read_text())
    assert [c["name"] for c in reference["cases"]] == [c[0] for c in CASES]
    for case, expected in zip(CASES, reference["cases"], strict=True):
        assert fingerprint(*case) == expected, case[0]


@pytest.mark.slow
@pytest.mark.skipif(not (SHARED_REFERENCE / "fingerprint.py").is_file(), reason="no ../shared/reference beside")
def test_the_pin_gives_the_second_hosts_weights():
    """../shared/reference's training, run through the documented switch (SEQREACH_MATH=avx2, nothing else), gives
    the weights that host computed under MKL_CBWR=AVX2 ATEN_CPU_CAPABILITY=avx2."""
    readme = (SHARED_REFERENCE / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| `MKL_CBWR=AVX2"))
    expected = re.search(r"`([0-9a-f]{64})`", row).group(1)
    result = subprocess.run(
        [sys.executable, str(SHARED_REFERENCE / "fingerprint.py")],
        env={**{k: v for k, v in os.environ.items() if k not in MATH}, "SEQREACH_MATH": "avx2"},
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads(result.stdout)["weights_sha256"] == expected


@pytest.mark.slow
def test_the_canary_tells_the_math_paths_apart():
    """The pin's canary in a fresh process: the pinned value; MKL's default and COMPATIBLE paths give others
    (so the check of a pin can fail), and a native run says it is unpinned but on one thread."""
    code = "from policies.compute import pin_math; import json; print(json.dumps(pin_math()))"
    pinned = _python(code, SEQREACH_MATH="avx2")
    assert pinned.returncode == 0, pinned.stderr[-2000:]
    state = json.loads(pinned.stdout)
    assert state["canary_matches"] and state["cpu_capability"] == "AVX2" and state["torch_threads"] == 1
    canaries = {state["canary"]}
    for extra in ({}, {"MKL_CBWR": "COMPATIBLE"}):
        native = _python(code, SEQREACH_MATH="native", **extra)
        assert native.returncode == 0, native.stderr[-2000:]
        other = json.loads(native.stdout)
        assert other["path"] == "native" and not other["canary_matches"] and other["torch_threads"] == 1
        canaries.add(other["canary"])
    assert len(canaries) == 3


def test_a_pin_after_torch_computed_is_an_error_and_before_it_holds():
    """MKL and ATen read the variables at their first computation, not at ``import torch``: a pin after an import
    holds, one after a matrix product is refused with the fix."""
    after_import = _python("import torch\nfrom policies import pin_math\nprint(pin_math()['canary_matches'])")
    assert after_import.returncode == 0 and after_import.stdout.strip() == "True", after_import.stderr[-2000:]
    late = _python(
        "import torch\ntorch.randn(5, 23) @ torch.randn(23, 7)\nfrom policies import pin_math\npin_math()",
    )
    assert late.returncode == 1 and "MathPinError: the avx2 math pin does not hold" in late.stderr
    assert "call policies.pin_math() before anything else" in late.stderr


@pytest.mark.slow
def test_train_bc_honours_the_switch_in_a_users_script():
    """SEQREACH_MATH=avx2 in the environment pins a user's process at its first train_bc; unset, nothing is pinned."""
    code = (
        "import sys; sys.path.insert(0, '.')\n"
        "from benchmarks.fingerprint import CASES, fingerprint\n"
        "from policies.compute import math_state\n"
        "print(fingerprint(*CASES[0])['weights_sha256'], math_state()['path'])"
    )
    expected = json.loads(REFERENCE.read_text())["cases"][0]["weights_sha256"]
    pinned = _python(code, SEQREACH_MATH="avx2")
    assert pinned.returncode == 0, pinned.stderr[-2000:]
    assert pinned.stdout.split() == [expected, "avx2"]
    unpinned = _python(code)
    assert unpinned.returncode == 0, unpinned.stderr[-2000:]
    assert unpinned.stdout.split()[1] == "unpinned"


def test_a_bad_math_path_is_one_line():
    from policies.compute import math_path
    from seqreach_gym.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="must be one of avx2, native, got 'fast'"):
        math_path("fast")
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--out", "/nonexistent/x"],
        env={**os.environ, "SEQREACH_MATH": "fast"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr and "got 'fast'" in result.stderr


def test_a_spawned_worker_computes_on_the_runs_math_path(tmp_path):
    """run.py's worker initializer, in a spawned process: the run's path (inherited) is pinned and checked."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from benchmarks.run import _init_worker
    from policies.compute import math_state

    with ProcessPoolExecutor(
        1, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(str(tmp_path),)
    ) as pool:
        state = pool.submit(math_state).result(timeout=300)
    assert state["path"] == "avx2" and state["canary_matches"] and state["torch_threads"] == 1
    assert state["variables"]["MKL_CBWR"] == "AVX2"


@pytest.mark.slow
def test_a_ray_task_computes_on_the_runs_math_path():
    """A Ray task started with the run's options sees the math variables and pins them (a local cluster)."""
    ray = pytest.importorskip("ray")
    from benchmarks.ray_executor import ray_options
    from policies.compute import pin_math

    ray.init(**ray_options(1, None))
    try:
        state = ray.get(ray.remote(num_cpus=1)(pin_math).remote(), timeout=300)
    finally:
        ray.shutdown()
    assert state["path"] == "avx2" and state["canary_matches"] and state["variables"]["ATEN_CPU_CAPABILITY"] == "avx2"


def _record(cpu_model: str, commit: str, path: str = "avx2") -> dict:
    return {
        "provenance": {
            "cpu": {"model": cpu_model, "flags": ["avx2", "fma"]},
            "versions": {"torch": "2.13.0+cpu"},
            "math": {"path": path, "canary": "fd9645ef1d0f0ff6"},
            "commit": commit,
        }
    }


def _with(record: dict, **given) -> dict:
    return {"provenance": {**record["provenance"], **given}}


def test_the_report_says_one_commit_one_pin_only_where_every_record_agrees():
    """Issue 54: one commit (nothing uncommitted), one pinned math path and canary, one set of versions, every record
    with provenance; hosts and CPUs may differ (the pin is what makes them agree), and are counted."""
    from benchmarks.provenance import pin_problems, provenance_spans, spans_sentence

    base = _with(_record("EPYC", "c0ffee"), host="aaa")
    agreed = [base, _with(_record("Xeon", "c0ffee"), host="bbb"), base]
    sentence = spans_sentence(provenance_spans(agreed))
    assert sentence.startswith("**one commit, one pin**: all 3 cells were computed at commit c0ffee on the avx2")
    assert "on 2 hosts (EPYC [avx2 fma]: 2; Xeon [avx2 fma]: 1)" in sentence
    apart = {
        "another commit": [base, _with(base, commit="d00d")],
        "uncommitted changes": [base, _with(base, commit="c0ffee+dirty")],
        "no commit": [_with(base, commit=None)],
        "no provenance": [base, {"success": 1.0}],
        "another canary": [base, _with(base, math={"path": "avx2", "canary": "0000"})],
        "an unpinned path": [_with(base, math={"path": "native", "canary": "fd9645ef1d0f0ff6"})],
        "other versions": [base, _with(base, versions={"torch": "2.14.0+cpu"})],
    }
    for why, records in apart.items():
        spans = provenance_spans(records)
        assert pin_problems(spans), why
        assert "one commit, one pin**" not in spans_sentence(spans), why
        assert 'Not "one commit, one pin": ' in spans_sentence(spans), why


def test_provenance_spans_and_the_reports_first_lines_say_when_they_are_mixed():
    from benchmarks.provenance import provenance_spans, spans_sentence
    from benchmarks.report import run_preamble

    one = provenance_spans([_record("EPYC", "abc"), _record("EPYC", "abc")])
    assert not one["mixed"] and spans_sentence(one).startswith("**one commit, one pin**: all 2 cells")
    dirty = spans_sentence(provenance_spans([_record("EPYC", "abc+dirty"), _record("EPYC", "abc+dirty")]))
    assert (
        dirty.startswith("every cell was computed on one CPU (EPYC [avx2 fma])")
        and "one commit, one pin**" not in dirty
    )
    mixed = provenance_spans([_record("EPYC", "abc"), _record("Xeon", "def", "native"), {"success": 1.0}])
    assert mixed["mixed"] and mixed["unrecorded"] == 1 and len(mixed["cpus"]) == 2
    sentence = spans_sentence(mixed)
    assert sentence.startswith("**mixed**: the 2 recorded cells span 2 CPUs") and "1 of the 3 cells" in sentence
    assert "2 math paths" in sentence and "2 commits" in sentence
    unknown = spans_sentence(provenance_spans([{}, {}]))
    assert unknown.startswith("none of the 2 cells records where it was computed")
    # the report's first lines (after the run's size) carry it
    summary = json.loads((ROOT / "results" / "paper" / "summary.json").read_text())
    records = summary["cells"][:2]
    records = [{**records[0], **_record("EPYC", "abc")}, {**records[1], **_record("Xeon", "abc")}]
    preamble = run_preamble(records, [])
    # two CPUs at one commit and one pin: the pin is what makes them agree, so the report counts them
    assert preamble[2].startswith("**Provenance:** **one commit, one pin**: all 2 cells")
    assert "(EPYC [avx2 fma]: 1; Xeon [avx2 fma]: 1)" in preamble[2]
    records[1] = {**records[1], **_record("Xeon", "def")}
    assert run_preamble(records, [])[2].startswith("**Provenance:** **mixed**: the 2 recorded cells span 2 CPUs")


@pytest.mark.slow
def test_a_cell_records_its_provenance_and_its_models_are_cached_per_math_path(tmp_path):
    """A computed cell's record names the CPU, versions, math path and commit; its models sit under the path's tag."""
    from benchmarks.provenance import host, math_tag

    out = tmp_path / "run"
    grid = "--experiments within --arms panda --depths 1 --seeds 0 --episodes 2 --demos 2 --epochs 1 --min-steps 0"
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *grid.split(), "--agents", "reactive", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    origin = summary["cells"][0]["provenance"]
    assert origin["math"]["path"] == "avx2" and origin["math"]["variables"]["MKL_CBWR"] == "AVX2"
    assert set(origin["versions"]) >= {"torch", "mkl", "numpy", "mujoco", "stable_baselines3", "imitation"}
    assert origin["commit"] and origin["cpu"]["model"]
    assert summary["provenance"]["mixed"] is False and summary["provenance"]["unrecorded"] == 0
    assert list((out / "cache" / "models").iterdir()) == [out / "cache" / "models" / math_tag()]
    report = (out / "REPORT.md").read_text()
    clean = not summary["cells"][0]["provenance"]["commit"].endswith("+dirty")
    assert ("**Provenance:** **one commit, one pin**: all 1 cell" in report) == clean
    assert clean or "**Provenance:** every cell was computed on one CPU" in report
    assert origin["host"] == host() and "gymnasium" in origin["versions"]


def test_a_host_whose_pinned_math_differs_is_warned_not_stopped():
    """Where the variables were set before the process started (a benchmark worker), a canary that differs is the
    host's libraries: a warning and the state say so, the run goes on. (Another host is simulated by another
    expected canary.)"""
    code = (
        "import warnings, torch\n"
        "import policies.compute as c\n"
        "c.PINNED_CANARY = '0' * 64\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    state = c.pin_math()\n"
        "print(state['canary_matches'], any('other bits than the reference' in str(w.message) for w in caught))\n"
    )
    pinned = {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"}
    result = _python(code, SEQREACH_MATH="avx2", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", **pinned)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == ["False", "True"]
