"""Diagnosis, grounding and feasibility on the symbolic interface (paper §4.8)."""

import json
import subprocess
import sys
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import numpy as np
import pytest

from policies.bodygeneral import AnalyticBaseController, AnalyticReachSkill, BodyGeneralAgent
from policies.diagnosis import NominalBaseline, record_episode, record_episodes
from policies.grounding import VLMGrounder, frame_hash, parse_answer, probe_scores, render_frame, stage_frames
from policies.typed_plans import GOALS, MissingCapabilityError, typed_plan, unconstrained_plan
from seqreach_gym import TaskKey, make
from wrappers.faults import Fault

ROOT = Path(__file__).resolve().parents[1]
ARM = TaskKey("panda", 3, "AgentPointer")
BASE = TaskKey("go2", 3, "AgentPointer", "Goto")


def _arm():
    return make(ARM), BodyGeneralAgent(AnalyticReachSkill(), ARM)


def _trace(fault, seed=11, key=ARM):
    env = make(key)
    agent = BodyGeneralAgent(AnalyticReachSkill(), key) if key.task == "SeqReach" else AnalyticBaseController()
    from wrappers.faults import FaultInjection

    wrapped = FaultInjection(env, fault)
    obs, _ = wrapped.reset(seed=seed)
    pointers, targets, qpos = [], [], []
    for _ in range(60):
        action, _ = agent.predict(obs)
        obs, _, terminated, truncated, info = wrapped.step(action)
        pointers.append(info["monitor"]["pointer"])
        targets.append(obs[-6:-3].copy())  # the active target the skill receives
        qpos.append(env.unwrapped.data.qpos.copy())
        if terminated or truncated:
            break
    return np.array(pointers), np.array(targets), np.array(qpos)


def test_each_fault_class_changes_the_episode_the_way_its_class_says():
    nominal = _trace(None)
    skip = _trace(Fault("deliberation", "skip", 5, 0.5, 1))
    assert not np.array_equal(skip[0], nominal[0]), "a deliberation fault changes the pointer sequence"
    offset = _trace(Fault("grounding", "offset", 5, 0.5, 1))
    n = min(len(offset[1]), len(nominal[1]))
    assert np.array_equal(offset[0][:5], nominal[0][:5])
    assert np.linalg.norm(offset[1][5:n] - nominal[1][5:n], axis=1).min() > 0.1, (
        "a grounding fault moves the skill's target"
    )
    payload = _trace(Fault("environmental", "payload", 5, 0.5, 1))
    np.testing.assert_array_equal(payload[1][:5], nominal[1][:5])
    m = min(len(payload[2]), len(nominal[2]))
    assert m > 6, "the episodes run past the fault"
    assert not np.allclose(payload[2][6:m], nominal[2][6:m]), "an environmental fault changes the physics"
    shove = _trace(Fault("environmental", "push", 3, 0.5, 1), key=BASE)
    assert not np.allclose(shove[2][3], _trace(None, key=BASE)[2][3])


def test_the_baseline_is_calibrated_on_nominal_episodes_only():
    env_factory = lambda: make(ARM)  # noqa: E731
    episodes = record_episodes(
        env_factory, BodyGeneralAgent(AnalyticReachSkill(), ARM), n_per_class=2, n_nominal=3, seed=0, body="arm"
    )
    nominal = [e for e in episodes if e.label == "nominal"]
    assert len(nominal) == 3 and len(episodes) == 3 + 3 * 2
    assert NominalBaseline.fit(episodes) == NominalBaseline.fit(nominal)
    with pytest.raises(ValueError, match="nominal"):
        NominalBaseline.fit([e for e in episodes if e.label != "nominal"])


def test_frames_regenerate_bit_identically():
    frames = stage_frames(0)
    assert frames == stage_frames(0) and frames != stage_frames(1)
    assert sum(f.near for f in frames) == 48 and sum(f.clear for f in frames) == 72
    assert all((f.distance < 0.1) == f.near for f in frames)
    assert all(abs(f.distance - 0.1) >= 0.03 for f in frames if f.clear)
    first = frame_hash(render_frame(frames[3], 1))
    render_frame(frames[4], 0)
    assert frame_hash(render_frame(frames[3], 1)) == first


def test_frame_design_2_frames_both_markers_and_leaves_the_shared_model_as_it_was():
    from policies.grounding import colour_heuristic, marker_masks, metres_per_pixel
    from seqreach_gym.models import load_arm_model

    model = load_arm_model("panda").model
    before = model.mat_rgba.copy(), model.geom_rgba.copy()
    frames = stage_frames(0, 8)
    seen = 0
    for frame in frames:
        image = render_frame(frame, 0)
        red, green = marker_masks(image)
        seen += red.sum() >= 20 and green.sum() >= 20
    assert seen >= 6, "the end effector and the target are in view in most frames"
    np.testing.assert_array_equal(model.mat_rgba, before[0])  # the arm's translucency is put back
    np.testing.assert_array_equal(model.geom_rgba, before[1])
    # the heuristic reads the markers' centres at the look-at scale: 0.08 m apart is near, 0.12 m is far
    canvas = np.full((480, 480, 3), 200, dtype=np.uint8)
    px = metres_per_pixel(canvas)
    for metres, near in ((0.08, True), (0.12, False)):
        image = canvas.copy()
        image[230:250, 100:120] = (240, 10, 10)
        offset = int(round(metres / px))
        image[230:250, 100 + offset : 120 + offset] = (10, 230, 10)
        assert colour_heuristic(image) is near
    assert colour_heuristic(canvas) is None  # no marker in view: no answer


@pytest.mark.slow
def test_probe_folds_are_fixed_by_seed():
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(40, 12)), np.array([0, 1] * 20)
    x[y == 1] += 0.3  # a weak signal, so which fold a frame falls in changes some predictions
    assert probe_scores(x, y, seed=3) == probe_scores(x, y, seed=3)
    assert probe_scores(x, y, seed=3)["random_forest"] != probe_scores(x, y, seed=4)["random_forest"]


def test_the_typed_planner_names_the_missing_capability():
    feasible = [g for g in GOALS if all(True for _ in g.steps)]
    refused = []
    for goal in feasible:
        try:
            typed_plan(goal)
        except MissingCapabilityError as exc:
            refused.append((goal.name, str(exc)))
    assert len(refused) == 6 and len(GOALS) == 20
    assert any("needs force_torque, which panda does not have" in message for _, message in refused)
    assert any("needs lidar, which go2 does not have" in message for _, message in refused)
    assert all(unconstrained_plan(goal) == goal.steps for goal in GOALS)


class _FakeVLM(BaseHTTPRequestHandler):
    answers = ["Yes", "no.", "maybe"]
    seen: list = []

    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        _FakeVLM.seen.append((self.path, body, self.headers.get("Authorization")))
        text = _FakeVLM.answers[(len(_FakeVLM.seen) - 1) % len(_FakeVLM.answers)]
        reply = json.dumps({"choices": [{"message": {"role": "assistant", "content": text}}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(reply)))
        self.end_headers()
        self.wfile.write(reply)

    def log_message(self, *args):
        pass


def test_the_vlm_adapter_speaks_the_openai_chat_protocol_and_parses_strictly():
    server = HTTPServer(("127.0.0.1", 0), _FakeVLM)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        grounder = VLMGrounder(f"http://127.0.0.1:{server.server_port}/v1", "qwen-test", api_key="secret")
        png = b"\x89PNG fake bytes"
        answers = grounder.judge([[png, png], [png, png], [png, png]], two_views=False)
        assert answers == [True, False, None]
        path, body, auth = _FakeVLM.seen[0]
        assert path == "/v1/chat/completions" and auth == "Bearer secret"
        assert body["model"] == "qwen-test" and body["temperature"] == 0
        content = body["messages"][0]["content"]
        assert content[0]["type"] == "text" and "10 centimeters" in content[0]["text"]
        assert [c["type"] for c in content[1:]] == ["image_url"] and content[1]["image_url"]["url"].startswith(
            "data:image/png;base64,"
        )
        grounder.judge([[png, png]], two_views=True)
        assert len(_FakeVLM.seen[-1][1]["messages"][0]["content"]) == 3, "two views send both images"
    finally:
        server.shutdown()
    assert parse_answer(" YES. ") is True and parse_answer("No") is False and parse_answer("yes, it is") is None


@pytest.mark.slow
def test_tiny_runs_of_the_three_records_write_their_tables(tmp_path):
    out = tmp_path / "layer"
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "run.py"),
            "--experiments",
            "diagnosis,grounding,feasibility",
            "--seeds",
            "0",
            "--episodes",
            "6",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=1200,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    tables = (out / "tables.md").read_text()
    for title in ("Failure attribution across bodies", "Grounding the predicate from pixels", "Feasibility screening"):
        assert title in tables
    assert "0.667 [0.578, 0.745]" in tables and "not measured" in tables and "refused: lidar missing" in tables


def test_a_record_of_one_episode_follows_the_plan():
    env, agent = _arm()
    episode = record_episode(env, agent, seed=2, fault=None)
    assert episode.success and episode.label == "nominal"
    assert episode.pointer[-1] == 2 and np.all(np.diff(episode.pointer) >= 0)
