"""Resume only the run a training state belongs to.

A training state (`PpoTrainer.save`) carries the identity of its run: the resolved config that shapes
what is learned, the sha256 of every input file and a fingerprint of the training code. `resume_or_start`
continues from the state only when the current run's identity is the same; otherwise it refuses, naming
what differs, instead of handing on the old run's weights as the new run's result. The keys that only
say how long or how often (`iterations`, `save_interval`, `resume`, time budgets) are not part of the
identity: raising `iterations` continues a run.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, is_dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from uniexo.errors import InputError

SCHEDULE_KEYS = frozenset({"iterations", "save_interval", "resume", "max_minutes", "eval_every"})  # how long, not what
CODE_PACKAGES = (
    "rl",
    "envs",
    "policies",
    "model",
    "coadapt",
    "learning",
    "motion",
    "training",
)  # what a training run executes
STATE_FILE = "last.pt"
PREVIOUS_FILE = "previous.pt"  # a fresh run's predecessor, kept until it has saved its own state


def file_sha256(path: str | Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def input_hashes(paths: Iterable[str | Path]) -> dict[str, str]:
    """sha256 of each input file (a folder: of its files, in name order), keyed by the path as given."""
    out = {}
    for p in paths:
        p = Path(p)
        if p.is_dir():
            h = hashlib.sha256()
            for f in sorted(x for x in p.rglob("*") if x.is_file()):
                h.update(f"{f.relative_to(p)}\0{file_sha256(f)}\0".encode())
            out[str(p)] = h.hexdigest()
        else:
            out[str(p)] = file_sha256(p)
    return out


def code_fingerprint(packages: Iterable[str] = CODE_PACKAGES) -> str:
    """sha256 over the source of the uniexo packages a training run executes (not its docs or reports)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            h.update(f"{f.relative_to(root)}\0".encode() + f.read_bytes())
    return h.hexdigest()[:16]


LIBRARIES = ("torch", "rsl-rl-lib", "mjlab", "mujoco", "mujoco-warp", "warp-lang")  # what computes a run's numbers


def library_versions(names: Iterable[str] = LIBRARIES) -> dict[str, str]:
    """The installed version of each library a training run computes with ("absent" where not installed): a
    state trained under one torch or mjlab is not the same run under another."""
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def _plain(value: Any) -> Any:
    if is_dataclass(value) and not isinstance(value, type):
        value = asdict(value)
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def run_identity(config: Mapping[str, Any], inputs: Iterable[str | Path], code: str | None = None) -> dict[str, Any]:
    """What defines a run: `config` (each value a dataclass or plain data; schedule keys dropped from the top level
    of each), the inputs' hashes, the code fingerprint (`code`: the stage's own, `pipeline.dvcfile.code_fingerprint`;
    default: the training packages) and the versions of the libraries that compute it."""
    resolved = {}
    for name, value in config.items():
        v = _plain(value)
        resolved[name] = {k: x for k, x in v.items() if k not in SCHEDULE_KEYS} if isinstance(v, dict) else v
    return {
        "config": resolved,
        "inputs": input_hashes(inputs),
        "code": code or code_fingerprint(),
        "libraries": library_versions(),
    }


def identity_differences(saved: Mapping[str, Any] | None, current: Mapping[str, Any], limit: int = 6) -> list[str]:
    """Dotted keys where two identities differ (a state without one differs as a whole)."""
    if saved is None:
        return ["(the state records no run identity: written by an older version)"]
    diffs: list[str] = []

    def walk(a: Any, b: Any, key: str) -> None:
        if isinstance(a, dict) and isinstance(b, dict):
            for k in sorted(set(a) | set(b)):
                walk(a.get(k), b.get(k), f"{key}.{k}" if key else str(k))
        elif a != b:
            diffs.append(f"{key}: {a!r} -> {b!r}" if not key.startswith("inputs.") else f"{key} changed")

    walk(dict(saved), dict(current), "")
    return diffs[:limit] + ([f"... {len(diffs) - limit} more"] if len(diffs) > limit else [])


def resume_or_start(trainer, state_dir: str | Path, resume: bool, identity: dict, log: Callable[[str], None]) -> Path:
    """The run's training-state folder, after resuming `trainer` from its last state when `resume` asks for it and
    the state belongs to this run (an error naming the differences otherwise). A fresh run (`resume: false`)
    moves an old state aside (`previous.pt`, said in the log), so that a later `resume: true` cannot pick it up
    and a fresh run that fails early loses nothing; a state of its own replaces the one aside only where the
    fresh run got as far as saving (a failed fresh run leaves `last.pt` absent, so the next fresh run keeps the
    older `previous.pt`)."""
    state_dir = Path(state_dir)
    last = state_dir / STATE_FILE
    trainer.run_identity = identity
    if not resume:
        if last.exists():  # kept, not deleted: this run may fail before it saves its own
            aside = state_dir / PREVIOUS_FILE
            last.replace(aside)
            log(
                f"resume: false: the previous training state is kept as {aside} until this run saves its own "
                f"(rename it to {STATE_FILE} and set resume: true to continue that run)"
            )
        return state_dir
    if not last.exists():
        log(f"resume: no training state at {last}; starting a fresh run")
        return state_dir
    state = trainer.read_state(last)  # read once: a paper-size state is hundreds of MB
    diffs = identity_differences(state.get("run_identity"), identity)
    if diffs:
        raise InputError(
            last,
            "this training state belongs to another run, so resuming would hand on its weights "
            "as this run's: " + "; ".join(diffs) + ". Set resume: false to start afresh (the old "
            f"state is then kept as {PREVIOUS_FILE})",
            field="resume",
        )
    trainer.load(last, state)
    log(f"resumed from {last} at iteration {trainer.iteration} (same config, inputs and code)")
    return state_dir
