"""Grounding the interface's predicate from pixels (paper §4.8, Table 6): staged frames, probes, and a VLM adapter.

The predicate is the one the plan checks: is the end effector within 0.1 m of
the target? Frames are staged deterministically from a seed: a panda pose near
home, the target marker placed at a chosen distance from the end effector
(balanced near and far; "clear" cases at least 3 cm from the threshold), drawn
from two cameras. Comparators: pixel probes trained on 16x16 and 64x64 frames
(scikit-learn), an untrained colour heuristic, and any vision-language model
served behind an OpenAI-compatible chat endpoint (vLLM, Ollama, ...), asked
one view or two views at a time and answered strictly ``yes`` or ``no``.

The frame design (:data:`FRAME_DESIGN` 2) was fixed before any probe saw it: each
camera looks at the midpoint of the end effector and the target from
:data:`FRAMING_DISTANCE`, so the farthest pair (0.25 m apart) fits with a margin
and a pixel spans the same length in every frame; both are drawn as opaque 2 cm
spheres in colours the scene lacks, the target red and the end effector green,
and the arm is drawn translucent, since the end-effector point sits inside the hand.
Design 1 (kept for its record) drew only the target, from a camera at the arm's
default view, where the 2 cm marker covered about a twentieth of a 16x16 cell.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import urllib.request
from dataclasses import asdict, dataclass

import numpy as np

THRESHOLD = 0.10  # m: the predicate's radius
CLEAR_MARGIN = 0.03  # m: a clear case is at least this far from the threshold
N_FRAMES = 96
PROBE_SIZE = 16
PROBE_SIZES = (16, 64)
CAMERAS = ({"azimuth": 135.0, "elevation": -25.0}, {"azimuth": 45.0, "elevation": -55.0})
FRAME_DESIGN = 2
FRAMING_DISTANCE = 0.55  # m from the midpoint: the view spans 2 * 0.55 * tan(22.5 deg) = 0.46 m
MARKER_RADIUS = 0.02  # m
ARM_ALPHA = 0.25  # the arm drawn translucent: the end-effector point sits inside the hand, hidden from most views
MIN_MARKER_PIXELS = 20  # fewer pixels of a marker's colour than this: the marker is hidden
TARGET_RGBA = np.array([0.95, 0.05, 0.05, 1.0], dtype=np.float32)
EE_RGBA = np.array([0.05, 0.9, 0.05, 1.0], dtype=np.float32)


@dataclass(frozen=True)
class StagedFrame:
    """One staged scene: the arm's configuration, the target, the true distance and label."""

    index: int
    qpos: tuple[float, ...]
    target: tuple[float, float, float]
    distance: float
    near: bool
    clear: bool

    def to_dict(self) -> dict:
        return asdict(self)


def stage_frames(seed: int = 0, n: int = N_FRAMES) -> list[StagedFrame]:
    """``n`` scenes, half near and half far, a quarter of each within 3 cm of the threshold (not clear)."""
    import mujoco  # lazy: loads MuJoCo

    from seqreach_gym.models import load_arm_model  # lazy: loads gymnasium-robotics

    am = load_arm_model("panda")
    data = mujoco.MjData(am.model)
    rng = np.random.default_rng(seed)
    home = am.home_qpos[am.qpos_adr]
    frames = []
    for i in range(n):
        near, clear = i % 2 == 0, (i // 2) % 4 != 3
        if near:
            distance = (
                rng.uniform(0.02, THRESHOLD - CLEAR_MARGIN)
                if clear
                else rng.uniform(THRESHOLD - CLEAR_MARGIN, THRESHOLD - 0.005)
            )
        else:
            distance = (
                rng.uniform(THRESHOLD + CLEAR_MARGIN, 0.25)
                if clear
                else rng.uniform(THRESHOLD + 0.005, THRESHOLD + CLEAR_MARGIN)
            )
        q = home + rng.uniform(-0.5, 0.5, am.n_joints)
        data.qpos[:] = am.home_qpos
        data.qpos[am.qpos_adr] = q
        mujoco.mj_kinematics(am.model, data)
        ee = data.site_xpos[am.ee_site_id].copy()
        direction = rng.normal(size=3)
        target = ee + direction / np.linalg.norm(direction) * distance
        target[2] = max(target[2], 0.03)
        true = float(np.linalg.norm(target - ee))
        frames.append(
            StagedFrame(
                i,
                tuple(map(float, q)),
                tuple(map(float, target)),
                true,
                true < THRESHOLD,
                abs(true - THRESHOLD) >= CLEAR_MARGIN,
            )
        )
    return frames


def render_frame(frame: StagedFrame, camera: int = 0) -> np.ndarray:
    """The scene of ``frame`` from camera ``camera`` (480x480 RGB; see the module docstring for the design)."""
    import mujoco  # lazy: loads MuJoCo

    env, viewer = _renderer()
    am = env.arm_model
    env.data.qpos[:] = am.home_qpos
    env.data.qpos[am.qpos_adr] = frame.qpos
    mujoco.mj_forward(env.model, env.data)
    ee = env.data.site_xpos[am.ee_site_id].copy()
    target = np.array(frame.target)
    env.frame_markers = [(target, MARKER_RADIUS, TARGET_RGBA), (ee, MARKER_RADIUS, EE_RGBA)]
    for name, value in CAMERAS[camera].items():
        setattr(viewer.cam, name, value)
    viewer.cam.lookat[:] = (ee + target) / 2
    viewer.cam.distance = FRAMING_DISTANCE
    model = env.model  # shared by every panda env of the process: the arm's translucency is put back at once
    saved = model.mat_rgba.copy(), model.geom_rgba.copy()
    arm = model.geom_bodyid > 0  # the world body holds the floor
    try:
        model.mat_rgba[np.unique(model.geom_matid[arm & (model.geom_matid >= 0)]), 3] *= ARM_ALPHA
        model.geom_rgba[arm, 3] *= ARM_ALPHA
        # With translucent geoms, the first render after a change of scene differs from the next ones in a few
        # pixels by one level; the second is the same every time, so a frame is the second.
        env.render()
        return np.asarray(env.render()).copy()
    finally:
        model.mat_rgba[:], model.geom_rgba[:] = saved


def metres_per_pixel(image: np.ndarray) -> float:
    """The length a pixel spans at the cameras' look-at distance (the free camera's 45 degree field of view)."""
    return 2 * FRAMING_DISTANCE * np.tan(np.radians(22.5)) / image.shape[0]


_RENDERER = None


def _renderer():
    """One rendering env per process, its viewer built by a first render."""
    global _RENDERER
    if _RENDERER is None:
        from seqreach_gym.env import SeqReachEnv  # lazy: loads gymnasium-robotics

        class FrameEnv(SeqReachEnv):
            """The panda, drawing the staged frame's markers instead of the task's targets."""

            frame_markers: list = []

            def _markers(self):
                return self.frame_markers

        env = FrameEnv("panda", 1, render_mode="rgb_array")
        env.reset(seed=0)
        env.render()
        _RENDERER = (env, env._renderer._get_viewer("rgb_array"))
    return _RENDERER


def frame_hash(image: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(image).tobytes()).hexdigest()[:16]


def png_bytes(image: np.ndarray) -> bytes:
    from PIL import Image  # lazy: loads Pillow

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()


def downsample(image: np.ndarray, size: int = PROBE_SIZE) -> np.ndarray:
    """Area-average ``image`` to ``size`` x ``size`` RGB in [0, 1], flattened."""
    h, w, _ = image.shape
    blocks = image[: h - h % size, : w - w % size].reshape(size, h // size, size, w // size, 3)
    return (blocks.mean(axis=(1, 3)) / 255.0).ravel()


def marker_masks(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of the red target and of the green end-effector marker (the scene has neither colour)."""
    r, g, b = np.moveaxis(image.astype(np.int32), -1, 0)
    return (r > g + 40) & (r > b + 40), (g > r + 30) & (g > b + 30)  # by hue: seen through the arm they fade


def colour_heuristic(image: np.ndarray) -> bool | None:
    """Untrained: "near" when the two markers' centres, in pixels at the look-at distance, lie within 0.1 m.

    It reads the image plane only (a separation along the view axis looks shorter), and a hidden marker is no
    answer (None, counted wrong).
    """
    red, green = marker_masks(image)
    if red.sum() < MIN_MARKER_PIXELS or green.sum() < MIN_MARKER_PIXELS:
        return None
    centres = [np.argwhere(mask).mean(axis=0) for mask in (red, green)]
    return bool(np.linalg.norm(centres[0] - centres[1]) * metres_per_pixel(image) < THRESHOLD)


def probe_scores(x: np.ndarray, y: np.ndarray, *, seed: int = 0, folds: int = 5) -> dict[str, dict]:
    """Logistic-regression and random-forest pixel probes, stratified k-fold cross-validated (folds fixed by seed)."""
    from sklearn.ensemble import RandomForestClassifier  # lazy: loads scikit-learn
    from sklearn.linear_model import LogisticRegression  # lazy: loads scikit-learn
    from sklearn.model_selection import StratifiedKFold, cross_val_predict  # lazy: loads scikit-learn
    from sklearn.pipeline import make_pipeline  # lazy: loads scikit-learn
    from sklearn.preprocessing import StandardScaler  # lazy: loads scikit-learn

    split = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    out = {}
    for name, model in (
        ("logistic_regression", make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))),
        ("random_forest", RandomForestClassifier(n_estimators=300, random_state=seed)),
    ):
        out[name] = {"predictions": cross_val_predict(model, x, y, cv=split).astype(bool).tolist()}
    return out


def scores(predictions, truth, clear) -> dict[str, float]:
    """Accuracy, F1 (near is positive) and accuracy on clear cases; an unparsed answer counts as wrong."""
    predictions = [None if p is None else bool(p) for p in predictions]
    truth, clear = np.asarray(truth, bool), np.asarray(clear, bool)
    correct = np.array([p is not None and p == t for p, t in zip(predictions, truth, strict=True)])
    positive = np.array([p is True for p in predictions])
    tp = np.sum(positive & truth)
    precision = tp / max(1, positive.sum())
    recall = tp / max(1, truth.sum())
    f1 = 0.0 if tp == 0 else 2 * precision * recall / (precision + recall)
    return {
        "accuracy": float(correct.mean()),
        "f1": float(f1),
        "clear_accuracy": float(correct[clear].mean()),
        "unparsed": int(sum(p is None for p in predictions)),
    }


# ----------------------------------------------------------------- VLM adapter
ONE_VIEW_PROMPT = (
    "The image shows a robot arm with a small green sphere at its tip (its end effector), and a small red sphere. "
    "Is the green sphere within 10 centimeters of the red sphere? Answer with exactly one word: yes or no."
)
TWO_VIEW_PROMPT = (
    "The two images show the same scene from two cameras: a robot arm with a small green sphere at its tip (its end "
    "effector), and a small red sphere. Using both views, is the green sphere within 10 centimeters of the red "
    "sphere? Answer yes only if both views agree that it is. Answer with exactly one word: yes or no."
)


class VLMError(RuntimeError):
    """The endpoint could not be reached or answered with something other than a chat completion."""


def parse_answer(text: str) -> bool | None:
    """Strictly ``yes`` or ``no`` (any case, an optional full stop); anything else is None (counted wrong)."""
    word = text.strip().lower().rstrip(".")
    return {"yes": True, "no": False}.get(word)


@dataclass(frozen=True)
class VLMGrounder:
    """Ask a vision-language model behind an OpenAI-compatible ``/chat/completions`` endpoint.

    Args:
        endpoint: The API base, e.g. ``http://localhost:8000/v1`` (vLLM) or ``http://localhost:11434/v1`` (Ollama).
        model: The model name the server knows.
        api_key: Sent as a bearer token when given.
        timeout: Seconds per request.
    """

    endpoint: str
    model: str
    api_key: str | None = None
    timeout: float = 120.0

    def request(self, images: list[bytes], prompt: str) -> dict:
        """The request body for ``images`` (PNG bytes) and ``prompt``: deterministic decoding, a few tokens."""
        content = [{"type": "text", "text": prompt}] + [
            {"type": "image_url", "image_url": {"url": "data:image/png;base64," + base64.b64encode(png).decode()}}
            for png in images
        ]
        return {
            "model": self.model,
            "messages": [{"role": "user", "content": content}],
            "temperature": 0,
            "max_tokens": 4,
        }

    def ask(self, images: list[bytes], prompt: str) -> bool | None:
        body = json.dumps(self.request(images, prompt)).encode()
        headers = {
            "Content-Type": "application/json",
            **({"Authorization": f"Bearer {self.api_key}"} if self.api_key else {}),
        }
        url = self.endpoint.rstrip("/") + "/chat/completions"
        try:
            with urllib.request.urlopen(
                urllib.request.Request(url, data=body, headers=headers), timeout=self.timeout
            ) as reply:
                answer = json.loads(reply.read())
            text = answer["choices"][0]["message"]["content"]
        except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
            raise VLMError(f"{url}: no chat completion ({type(exc).__name__}: {exc})") from exc
        return parse_answer(text if isinstance(text, str) else "")

    def judge(self, views: list[list[bytes]], two_views: bool) -> list[bool | None]:
        prompt = TWO_VIEW_PROMPT if two_views else ONE_VIEW_PROMPT
        return [self.ask(v if two_views else v[:1], prompt) for v in views]
