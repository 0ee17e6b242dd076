"""The MLflow model registry entry of each bundle, and resolving `models:/NAME/VERSION` back to files.

A bundle is logged as the artifacts of an MLflow run (the caller's active run, or a new one in
experiment "export") and registered as a new version of `uniexo-exo-controller`, tagged with the
bundle hash, the git commit and the runs whose checkpoints it came from. Flashing accepts either
a bundle directory or such a URI. Every call goes through the stages' tracking client
(`uniexo.tracking.tracking_client`: the project's tracking URI, short HTTP retries), so an unreachable
server costs seconds, not minutes of retries.
"""

from __future__ import annotations

import json
import logging
import sys
import tempfile
from pathlib import Path
from typing import Any

from uniexo.errors import InputError
from uniexo.tracking import TrackingStoreError, describe_error, experiment_id, tracking_client, tracking_uri

log = logging.getLogger(__name__)

REGISTERED_MODEL = "uniexo-exo-controller"
ARTIFACT_PATH = "bundle"


def register_bundle(
    bundle_dir: str | Path,
    *,
    name: str = REGISTERED_MODEL,
    experiment: str = "export",
    source_run_ids: list[str] | None = None,
) -> dict[str, Any]:
    """Log the bundle and create a registry version; returns {name, version, run_id, uri, bundle_sha256}."""
    import mlflow  # lazy: mlflow (~1.5 s); flash resolves local bundle paths through this module
    from mlflow.exceptions import MlflowException  # lazy: as mlflow

    bundle_dir = Path(bundle_dir)
    manifest = json.loads((bundle_dir / "manifest.json").read_text())
    run_ids = sorted({*(source_run_ids or []), *manifest.get("source", {}).get("run_ids", [])})
    client = tracking_client()
    active = mlflow.active_run()
    if active is not None:  # the caller's run
        run_id, artifact_uri, own = active.info.run_id, active.info.artifact_uri, False
    else:
        run = client.create_run(experiment_id(client, experiment), run_name=f"export-{manifest['bundle_sha256'][:12]}")
        run_id, artifact_uri, own = run.info.run_id, run.info.artifact_uri, True
    status = "FAILED"
    try:
        client.log_artifacts(run_id, str(bundle_dir), artifact_path=ARTIFACT_PATH)
        client.set_tag(run_id, "bundle_sha256", manifest["bundle_sha256"])
        client.set_tag(run_id, "git_commit", manifest.get("git_commit", "unknown"))
        client.log_metric(run_id, "export_parity_max_abs_err", float(manifest.get("parity_max_abs_err", float("nan"))))
        try:
            client.get_registered_model(name)
        except MlflowException as exc:
            if exc.error_code != "RESOURCE_DOES_NOT_EXIST":
                raise
            client.create_registered_model(
                name, description="UniExo per-leg hip exoskeleton controller bundles (ONNX + sidecar)"
            )
        tags = {
            "bundle_sha256": manifest["bundle_sha256"],
            "git_commit": str(manifest.get("git_commit")),
            "source_run_ids": ",".join(run_ids),
            "checkpoint_sha256": manifest.get("source", {}).get("checkpoint_sha256", ""),
        }
        mv = client.create_model_version(name=name, source=f"{artifact_uri}/{ARTIFACT_PATH}", run_id=run_id, tags=tags)
        status = "FINISHED"
    finally:
        if own:
            try:
                client.set_terminated(run_id, status)
            except Exception:  # noqa: BLE001 - the server went away mid-way: the first error is the one to report
                if status == "FINISHED":
                    raise
    info = {
        "name": name,
        "version": int(mv.version),
        "run_id": run_id,
        "uri": f"models:/{name}/{mv.version}",
        "bundle_sha256": manifest["bundle_sha256"],
    }
    log.info("registered %s (bundle %s)", info["uri"], manifest["bundle_sha256"][:12])
    return info


def register_or_warn(
    bundle_dir: str | Path, *, source_run_ids: list[str] | None = None, warn=None
) -> dict[str, Any] | None:
    """`register_bundle`, but a tracking failure is one warning line and None: the bundle on disk is
    the export's output (written and verified before this), the registry entry is bookkeeping."""
    try:
        return register_bundle(bundle_dir, source_run_ids=source_run_ids)
    except Exception as exc:  # noqa: BLE001 - any tracking failure (as in the stages' StageRun)
        msg = (
            f"uniexo export: warning: registering the bundle in the MLflow registry at {tracking_uri()} failed "
            f"({describe_error(exc)}); the bundle at {bundle_dir} is written and verified; run the export again to "
            "register it once the server is back."
        )
        (warn or (lambda m: print(m, file=sys.stderr, flush=True)))(msg)
        return None


def parse_model_uri(ref: str) -> tuple[str, str]:
    """`models:/NAME/VERSION` -> (NAME, VERSION); only numeric versions name one exact bundle."""
    parts = ref[len("models:/") :].split("/")
    if not ref.startswith("models:/") or len(parts) != 2 or not parts[0] or not parts[1].isdigit():
        raise InputError(ref, "expected models:/NAME/VERSION with a numeric version")
    return parts[0], parts[1]


def registry_version(ref: str):
    """The registry entry of `models:/NAME/VERSION` (nothing downloaded): a clear error when the
    version does not exist, a different one when the registry cannot be reached."""
    from mlflow.exceptions import MlflowException  # lazy: as mlflow

    name, version = parse_model_uri(ref)
    try:
        client = tracking_client()
    except TrackingStoreError as exc:
        raise InputError(ref, f"the model registry at {tracking_uri()} cannot be used ({describe_error(exc)})") from exc
    try:
        return client.get_model_version(name, version)
    except MlflowException as exc:
        if exc.error_code in ("RESOURCE_DOES_NOT_EXIST", "NOT_FOUND"):
            raise InputError(ref, f"no such registry version at {client.tracking_uri}") from exc
        raise InputError(ref, f"the model registry at {client.tracking_uri} failed ({describe_error(exc)})") from exc
    except Exception as exc:  # noqa: BLE001 - connection errors surface as requests/urllib3 exceptions
        raise InputError(
            ref, f"the model registry at {client.tracking_uri} cannot be reached ({describe_error(exc)})"
        ) from exc


def resolve_bundle(ref: str | Path, dst: str | Path | None = None) -> Path:
    """A bundle directory for `ref`: a local path as is, or `models:/NAME/VERSION` downloaded."""
    ref_s = str(ref)
    if not ref_s.startswith("models:/"):
        p = Path(ref_s)
        if not (p / "manifest.json").is_file():
            raise InputError(p, "not a bundle directory (no manifest.json); pass a bundle path or models:/NAME/VERSION")
        return p
    import mlflow  # lazy: mlflow (~1.5 s); flash resolves local bundle paths through this module

    name, version = parse_model_uri(ref_s)
    mv = registry_version(ref_s)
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
