"""Stage `export`: the exoskeleton controller as the device bundle, parity-checked and registered.

The co-adapted controller (`coadapt`; `export.controller: predictor` picks the Stage-1 one) goes
through `uniexo.export.bundle.export_bundle`, the code `uniexo export` runs: ONNX + sidecar, with
onnxruntime checked against torch on windows of the validation clips' hip kinematics. The bundle is
registered as a new version of `uniexo-exo-controller` (`export.registry`), tagged with the run that
trained the controller; an unreachable registry is one warning, the bundle stays written. The bundle
itself holds no run ids or registry versions (they change on every run), so a rerun writes the same
files; they go to the stage's MLflow run.
"""

from __future__ import annotations

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.export.registry import register_or_warn
from uniexo.io import write_json
from uniexo.pipeline.context import StageContext

CONTROLLERS = {
    "coadapt": ("coadapt", artifacts.coadapt_exo_checkpoint),
    "predictor": ("train_predictor", artifacts.predictor_checkpoint),
}


def run_export(ctx: StageContext) -> None:
    from uniexo.export.bundle import (  # lazy: the bundle writer loads torch and onnx (~1.8 s)
        export_bundle,
        windows_from_motion,
    )

    sec = ctx.section
    stage, checkpoint_of = CONTROLLERS[sec.controller]
    checkpoint = checkpoint_of()
    if not checkpoint.exists():
        raise InputError(checkpoint, f"missing: run `dvc repro {stage}` first", field="export.controller")
    windows = windows_from_motion(artifacts.retarget_validation(), max_windows=sec.parity_windows, seed=ctx.cfg.seed)
    ctx.log(f"exporting the {sec.controller} controller ({checkpoint}); parity on {len(windows)} validation windows")
    manifest = export_bundle(checkpoint, artifacts.export_bundle(), windows=windows)
    metrics = {
        "controller": sec.controller,
        "checkpoint": checkpoint.as_posix(),
        "checkpoint_sha256": manifest["source"]["checkpoint_sha256"],
        "bundle_sha256": manifest["bundle_sha256"],
        "parity_max_abs_err": manifest["parity_max_abs_err"],
        "parity_windows": len(windows),
        "files": len(manifest["files"]),
    }
    write_json(artifacts.export_metrics(), metrics)
    source = ctx.run.link_runs([stage], prefix="uniexo.trained_by.")
    ctx.run.log_metrics({"parity_max_abs_err": manifest["parity_max_abs_err"], "parity_windows": len(windows)})
    ctx.run.set_tags({"bundle_sha256": manifest["bundle_sha256"], "controller": sec.controller})
    for name in ("manifest.json", "sidecar.json"):
        ctx.run.log_artifact(artifacts.export_bundle() / name, "bundle")
    registered = None
    if sec.register:
        registered = register_or_warn(
            artifacts.export_bundle(), source_run_ids=sorted(source.values()), warn=lambda m: print(m, flush=True)
        )
    if registered:
        ctx.run.set_tags({"registry_uri": registered["uri"]})
        ctx.run.log_metrics({"registry_version": registered["version"]})
    where = registered["uri"] if registered else "not registered"
    ctx.log(
        f"bundle {manifest['bundle_sha256'][:12]} at {artifacts.export_bundle()}, parity max abs err "
        f"{manifest['parity_max_abs_err']:.2g}; registry: {where}"
    )
