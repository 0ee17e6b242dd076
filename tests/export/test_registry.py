import pytest

from uniexo.errors import InputError
from uniexo.export.bundle import export_bundle
from uniexo.export.registry import REGISTERED_MODEL, register_bundle, resolve_bundle


@pytest.fixture
def tracking(tmp_path, monkeypatch):
    import mlflow

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setenv("MLFLOW_REGISTRY_URI", uri)
    mlflow.set_tracking_uri(uri)
    mlflow.set_registry_uri(uri)
    (tmp_path / "mlruns").mkdir()
    monkeypatch.chdir(tmp_path)  # default artifact root lands in tmp_path
    yield uri


def test_each_export_is_a_new_version_and_resolves_back(checkpoint, tmp_path, tracking):
    from mlflow.tracking import MlflowClient

    from uniexo_pi.bundle import verify_bundle

    m1 = export_bundle(checkpoint, tmp_path / "b1")
    v1 = register_bundle(tmp_path / "b1", source_run_ids=["run-xyz"])
    v2 = register_bundle(tmp_path / "b1")
    assert (v1["version"], v2["version"]) == (1, 2) and v1["uri"] == f"models:/{REGISTERED_MODEL}/1"
    mv = MlflowClient().get_model_version(REGISTERED_MODEL, "1")
    assert mv.tags["bundle_sha256"] == m1["bundle_sha256"]
    assert mv.tags["source_run_ids"] == "run-abc,run-xyz"
    local = resolve_bundle("models:/uniexo-exo-controller/1", tmp_path / "dl")
    assert verify_bundle(local)["bundle_sha256"] == m1["bundle_sha256"]
    assert resolve_bundle(tmp_path / "b1") == tmp_path / "b1"
    with pytest.raises(InputError, match="no such registry version"):
        resolve_bundle("models:/uniexo-exo-controller/9")
    with pytest.raises(InputError, match="NAME/VERSION"):
        resolve_bundle("models:/uniexo-exo-controller/latest")
    with pytest.raises(InputError, match="not a bundle"):
        resolve_bundle(tmp_path)


def test_an_unusable_sqlite_registry_is_one_line_naming_the_version(tmp_path, monkeypatch):
    """Was: a traceback from the client's store check (or, before it, ~100 s of SQLAlchemy retries)."""
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'gone' / 'mlflow.db'}")
    with pytest.raises(InputError) as err:
        resolve_bundle("models:/uniexo-exo-controller/3", tmp_path / "dl")
    assert str(err.value) == (
        f"models:/uniexo-exo-controller/3: the model registry at sqlite:///{tmp_path / 'gone' / 'mlflow.db'} cannot be "
        f"used (TrackingStoreError: its folder {tmp_path / 'gone'} does not exist (create it first))"
    )
