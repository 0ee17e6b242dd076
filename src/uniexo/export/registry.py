"""The MLflow model registry entry of each bundle, and resolving `models:/NAME/VERSION` back to files.

A bundle is logged as the artifacts of an MLflow run (the caller's active run, or a new one in
experiment "export") and registered as a new version of `uniexo-exo-controller`, tagged with the
bundle hash, the git commit and the runs whose checkpoints it came from. Flashing accepts either
a bundle directory or such a URI.
"""

from __future__ import annotations

import json
import logging
import tempfile
from pathlib import Path
from typing import Any

from uniexo.errors import InputError

log = logging.getLogger(__name__)

REGISTERED_MODEL = "uniexo-exo-controller"
ARTIFACT_PATH = "bundle"


def register_bundle(bundle_dir: str | Path, *, name: str = REGISTERED_MODEL, experiment: str = "export",
                    source_run_ids: list[str] | None = None) -> dict[str, Any]:
    """Log the bundle and create a registry version; returns {name, version, run_id, uri, bundle_sha256}."""
    import mlflow
    from mlflow.tracking import MlflowClient

    bundle_dir = Path(bundle_dir)
    manifest = json.loads((bundle_dir / "manifest.json").read_text())
    run_ids = sorted({*(source_run_ids or []), *manifest.get("source", {}).get("run_ids", [])})
    client = MlflowClient()
    active = mlflow.active_run()
    if active is None:
        mlflow.set_experiment(experiment)
        run_ctx = mlflow.start_run(run_name=f"export-{manifest['bundle_sha256'][:12]}")
    else:
        run_ctx = None
    try:
        run = mlflow.active_run()
        mlflow.log_artifacts(str(bundle_dir), artifact_path=ARTIFACT_PATH)
        mlflow.set_tags({"bundle_sha256": manifest["bundle_sha256"], "git_commit": manifest.get("git_commit", "unknown")})
        mlflow.log_metric("export_parity_max_abs_err", float(manifest.get("parity_max_abs_err", float("nan"))))
        try:
            client.get_registered_model(name)
        except Exception:  # not registered yet
            client.create_registered_model(name, description="UniExo per-leg hip exoskeleton controller bundles (ONNX + sidecar)")
        tags = {"bundle_sha256": manifest["bundle_sha256"], "git_commit": str(manifest.get("git_commit")),
                "source_run_ids": ",".join(run_ids), "checkpoint_sha256": manifest.get("source", {}).get("checkpoint_sha256", "")}
        mv = client.create_model_version(name=name, source=f"{run.info.artifact_uri}/{ARTIFACT_PATH}",
                                         run_id=run.info.run_id, tags=tags)
        run_id = run.info.run_id
    finally:
        if run_ctx is not None:
            mlflow.end_run()
    info = {"name": name, "version": int(mv.version), "run_id": run_id, "uri": f"models:/{name}/{mv.version}",
            "bundle_sha256": manifest["bundle_sha256"]}
    log.info("registered %s (bundle %s)", info["uri"], manifest["bundle_sha256"][:12])
    return info


def resolve_bundle(ref: str | Path, dst: str | Path | None = None) -> Path:
    """A bundle directory for `ref`: a local path as is, or `models:/NAME/VERSION` downloaded."""
    ref_s = str(ref)
    if not ref_s.startswith("models:/"):
        p = Path(ref_s)
        if not (p / "manifest.json").is_file():
            raise InputError(p, "not a bundle directory (no manifest.json); pass a bundle path or models:/NAME/VERSION")
        return p
    import mlflow
    from mlflow.tracking import MlflowClient

    parts = ref_s[len("models:/"):].split("/")
    if len(parts) != 2 or not parts[1].isdigit():
        raise InputError(ref_s, "expected models:/NAME/VERSION with a numeric version")
    name, version = parts
    try:
        mv = MlflowClient().get_model_version(name, version)
    except Exception as exc:
        raise InputError(ref_s, f"no such registry version ({exc.__class__.__name__})") from exc
    dst = Path(dst) if dst else Path(tempfile.mkdtemp(prefix=f"{name}-v{version}-"))
    local = Path(mlflow.artifacts.download_artifacts(artifact_uri=mv.source, dst_path=str(dst)))
    if not (local / "manifest.json").is_file():
        cand = [p.parent for p in local.rglob("manifest.json")]
        if len(cand) != 1:
            raise InputError(ref_s, f"downloaded artifacts at {local} hold {len(cand)} bundles; expected one")
        local = cand[0]
    expected = mv.tags.get("bundle_sha256")
    got = json.loads((local / "manifest.json").read_text())["bundle_sha256"]
    if expected and expected != got:
        raise InputError(ref_s, f"bundle hash {got} differs from the registry tag {expected}")
    return local
