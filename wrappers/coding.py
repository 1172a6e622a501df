"""Codings of the planner-to-skill channel: the active-target offset as tokens or latents.

* Token (V2): the offset's direction snapped to the nearest of the 26 neighbour
  directions of a 3x3x3 grid, times one of 3 magnitude bins: a 78-way one-hot,
  in the style of language-token action coding.
* Latent (V3): a softmax over negative squared distances of the offset to 8
  centroids, in the style of continuous intent latents. Centroids come from
  seeded k-means on expert offsets (:func:`fit_latent_codebook`).
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from seqreach_gym.errors import CodebookError

TOKEN_DIRECTIONS: np.ndarray = np.array(
    [d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)], dtype=np.float64
)
TOKEN_DIRECTIONS /= np.linalg.norm(TOKEN_DIRECTIONS, axis=1, keepdims=True)
DEFAULT_MAGNITUDE_EDGES: tuple[float, float] = (0.1, 0.25)  # m: bins [0, .1), [.1, .25), [.25, inf)
N_TOKENS = len(TOKEN_DIRECTIONS) * (len(DEFAULT_MAGNITUDE_EDGES) + 1)  # 78
N_LATENTS = 8


def token_index(offset: np.ndarray, magnitude_edges=DEFAULT_MAGNITUDE_EDGES) -> int:
    """``direction * n_magnitudes + magnitude`` of a 3-D offset."""
    offset = np.asarray(offset, dtype=np.float64)
    direction = int(np.argmax(TOKEN_DIRECTIONS @ offset))
    length = math.sqrt(float(offset @ offset))
    magnitude = sum(length >= edge for edge in magnitude_edges)
    return direction * (len(magnitude_edges) + 1) + magnitude


def decode_token(index: int, magnitude_edges=DEFAULT_MAGNITUDE_EDGES) -> tuple[np.ndarray, int]:
    """The unit direction and magnitude bin of a token."""
    n_magnitudes = len(magnitude_edges) + 1
    return TOKEN_DIRECTIONS[index // n_magnitudes], index % n_magnitudes


def token_lengths(magnitude_edges=DEFAULT_MAGNITUDE_EDGES) -> tuple[float, ...]:
    """One length (m) standing for each magnitude bin: a bounded bin's midpoint, the open top bin's lower edge."""
    edges = (0.0, *(float(e) for e in magnitude_edges))
    return (*((low + high) / 2 for low, high in itertools.pairwise(edges)), edges[-1])


def decode_token_offset(index: int, magnitude_edges=DEFAULT_MAGNITUDE_EDGES) -> np.ndarray:
    """The offset a token stands for: its unit direction times its bin's length (:func:`token_lengths`)."""
    direction, magnitude = decode_token(index, magnitude_edges)
    return direction * token_lengths(magnitude_edges)[magnitude]


def encode_token(offset: np.ndarray, magnitude_edges=DEFAULT_MAGNITUDE_EDGES) -> np.ndarray:
    """The 78-way one-hot of an offset, float32."""
    one_hot = np.zeros(len(TOKEN_DIRECTIONS) * (len(magnitude_edges) + 1), dtype=np.float32)
    one_hot[token_index(offset, magnitude_edges)] = 1.0
    return one_hot


@dataclass(frozen=True)
class LatentCodebook:
    """Centroids (shape (8, 3), m) and softmax temperature (m^2) of the latent coding."""

    centroids: np.ndarray
    temperature: float

    def __post_init__(self) -> None:
        centroids = np.asarray(self.centroids, dtype=np.float64)
        if centroids.shape != (N_LATENTS, 3) or not np.all(np.isfinite(centroids)):
            raise CodebookError(
                f"latent centroids must be a finite ({N_LATENTS}, 3) array, got shape {centroids.shape}"
            )
        if not (np.isfinite(self.temperature) and self.temperature > 0):
            raise CodebookError(f"latent temperature must be a positive number, got {self.temperature!r}")
        object.__setattr__(self, "centroids", centroids)
        object.__setattr__(self, "_scaled_centroids", centroids * (2.0 / self.temperature))
        object.__setattr__(self, "_bias", -np.sum(centroids * centroids, axis=1) / self.temperature)

    def encode(self, offset: np.ndarray) -> np.ndarray:
        """Soft assignment of ``offset`` to the centroids: a probability vector, float32.

        ``softmax(-|c - o|^2 / T)``; the ``|o|^2`` term is the same for every
        centroid and cancels, leaving one small mat-vec.
        """
        logits = self._scaled_centroids @ np.asarray(offset, dtype=np.float64) + self._bias
        weights = np.exp(logits - logits.max())
        weights /= weights.sum()
        return weights.astype(np.float32)

    def decode(self, weights: np.ndarray) -> np.ndarray:
        """The offset a code stands for: the centroids' mean under its weights (shape (..., 8) to (..., 3), m)."""
        return np.asarray(weights, dtype=np.float64) @ self.centroids

    def to_json(self, **provenance) -> str:
        return json.dumps(
            {"centroids": self.centroids.tolist(), "temperature": self.temperature, **provenance}, indent=2
        )

    @classmethod
    def from_json(cls, text: str) -> LatentCodebook:
        data = json.loads(text)
        return cls(np.asarray(data["centroids"], dtype=np.float64), float(data["temperature"]))


DEFAULT_CODEBOOK_FILE = "latent_centroids.json"


def default_latent_codebook() -> LatentCodebook:
    """The codebook shipped with the package (regenerate with ``python benchmarks/fit_latent.py``)."""
    return LatentCodebook.from_json(resources.files("wrappers").joinpath(DEFAULT_CODEBOOK_FILE).read_text())


TARGET_CONFIDENCE = 0.9  # the V3 rule: mean top-centroid probability on held-out offsets


def _offsets_array(offsets) -> np.ndarray:
    offsets = np.asarray(offsets, dtype=np.float64)
    if offsets.ndim != 2 or offsets.shape[1] != 3 or len(offsets) < N_LATENTS:
        raise CodebookError(f"need an (N >= {N_LATENTS}, 3) array of offsets, got {offsets.shape}")
    return offsets


def mean_top_probability(centroids: np.ndarray, temperature: float, offsets: np.ndarray) -> float:
    """How confident the code is: the mean over ``offsets`` of its largest centroid probability."""
    codebook = LatentCodebook(centroids, temperature)
    logits = offsets @ codebook._scaled_centroids.T + codebook._bias
    logits -= logits.max(axis=1, keepdims=True)
    weights = np.exp(logits)
    return float(np.mean(weights.max(axis=1) / weights.sum(axis=1)))


def temperature_for_confidence(centroids: np.ndarray, offsets, confidence: float = TARGET_CONFIDENCE) -> float:
    """The softest temperature (m^2) whose code still has mean top probability >= ``confidence`` on ``offsets``.

    The mean top probability falls monotonically from 1 (T -> 0, a one-hot code)
    to 1/8 (T -> inf), so bisection on log T finds it.
    """
    offsets = _offsets_array(offsets)
    low, high = np.log(1e-9), np.log(10.0)
    if mean_top_probability(centroids, float(np.exp(low)), offsets) < confidence:
        raise CodebookError(f"no temperature reaches a mean top probability of {confidence} on these offsets")
    for _ in range(60):
        mid = (low + high) / 2
        if mean_top_probability(centroids, float(np.exp(mid)), offsets) >= confidence:
            low = mid
        else:
            high = mid
    return float(np.exp(low))


def fit_latent_codebook(
    offsets: np.ndarray, held_out: np.ndarray, *, seed: int, confidence: float = TARGET_CONFIDENCE
) -> LatentCodebook:
    """Seeded k-means (k-means++ start) of ``offsets`` (shape (N, 3)) into 8 centroids.

    The temperature follows a rule fixed before any V3 agent is trained: the
    softest one at which the code's mean top-centroid probability on
    ``held_out`` offsets (other episodes) is ``confidence`` (0.9), so the code
    is close to the ~3-bit assignment the paper bounds rather than a soft
    code whose log-ratios give the offset back linearly.
    """
    from scipy.cluster.vq import kmeans2  # lazy: loads SciPy

    offsets = _offsets_array(offsets)
    centroids, _ = kmeans2(offsets, N_LATENTS, iter=50, minit="++", seed=np.random.default_rng(seed))
    return LatentCodebook(centroids, temperature_for_confidence(centroids, held_out, confidence))


def write_codebook(codebook: LatentCodebook, path: Path, **provenance) -> None:
    path.write_text(codebook.to_json(**provenance) + "\n")
