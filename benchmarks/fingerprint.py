"""Fingerprints of tiny trainings: weights' SHA-256 and held-out episodes, to compare math across hosts (issue 48).

``tests/data/math_reference.json`` holds them as computed on the reference host
under the ``avx2`` math pin; ``tests/test_math_pin.py`` recomputes them, and any
host whose pinned math differs fails it. Regenerate (only when the training
itself changes, and say so in the commit):

    python -m benchmarks.fingerprint --write tests/data/math_reference.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from benchmarks.provenance import provenance
from policies.io import write_text_atomic

# (name, env id, agent) over views, depths, arms and both engines; each trains in a few seconds
CASES = (
    ("skill-panda-K1", "SeqReach-panda-K1-AgentPointer-v0", "bc"),
    ("reactive-kinova-K2", "SeqReach-kinova_gen3-K2-NoHint-v0", "bc"),
    ("oracle-ur10e-K2", "SeqReach-ur10e-K2-Hint-v0", "bc"),
    ("gru-panda-K2", "SeqReach-panda-K2-NoHint-v0", "gru"),
)
N_DEMOS, N_EPOCHS, N_EPISODES, EVAL_SEED = 4, 4, 3, 1_000_000


def weights_sha256(module) -> str:
    """SHA-256 over ``module.state_dict()`` in sorted order: each name's bytes, then its tensor's bytes (the definition
    ``../shared/reference/fingerprint.py`` uses, so the hashes compare; ``policies.checkpoints.tensor_digest`` also
    hashes dtypes and shapes)."""
    digest = hashlib.sha256()
    for name, tensor in sorted(module.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def fingerprint(name: str, env_id: str, agent: str) -> dict:
    """Train case ``name`` on this process's math path and score it: weights, demos and episodes."""
    from policies import AgentConfig, collect_demos, evaluate, train_bc, train_recurrent_bc  # lazy: loads torch

    demos = collect_demos(env_id, N_DEMOS, seed=0)
    if agent == "gru":
        trained = train_recurrent_bc(env_id, demos, hidden_size=32, epochs=N_EPOCHS, seed=0)
        module = trained.module
    else:
        trained = train_bc(env_id, demos, seed=0, config=AgentConfig(n_epochs=N_EPOCHS, min_gradient_steps=0))
        module = trained.policy
    result = evaluate(trained, env_id, n_episodes=N_EPISODES, seed=EVAL_SEED)
    episodes = result.to_dict()
    return {
        "name": name,
        "env_id": env_id,
        "agent": agent,
        "demos_sha256": hashlib.sha256(b"".join(t.obs.tobytes() + t.acts.tobytes() for t in demos)).hexdigest(),
        "weights_sha256": weights_sha256(module),
        "success": result.success_rate,
        "lengths": episodes["lengths"],
        "subgoals_reached": episodes["subgoals_reached"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=Path, help="write the fingerprints (with this host's provenance) here")
    args = parser.parse_args(argv)
    from policies.compute import pin_math  # lazy: loads gymnasium-robotics

    pin_math()
    cases = [fingerprint(*case) for case in CASES]
    out = {"provenance": provenance(), "cases": cases}
    text = json.dumps(out, indent=1, sort_keys=True) + "\n"
    if args.write is not None:
        write_text_atomic(args.write, text)
        print(f"wrote {args.write}")
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
