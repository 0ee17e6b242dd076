"""The README's two screenshots, after a `make repro`: the report and the MLflow dashboard `make ui` opens.

    python scripts/screenshots.py            # docs/report.png, docs/mlflow_runs.png (needs Debian's chromium)

Headless Chromium as the browser tests drive it (`tests/dashboard.py`): the report from its file, the
dashboard from `mlflow server` over this checkout's `mlflow.db`, on the runs view `make ui` opens.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "src"), str(ROOT)]

from tests.dashboard import chromium, mlflow_server, screenshot  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    ap.add_argument("--db", type=Path, default=ROOT / "mlflow.db")
    args = ap.parse_args()
    if chromium() is None:
        print("error: Debian's chromium is not installed (apt-get install chromium)", file=sys.stderr)
        return 2
    report = ROOT / "reports" / "index.html"
    shot = screenshot(report.as_uri(), args.out / "report.png", budget_ms=8000, size="1300,1600")
    print(f"{report} -> {shot}")
    if not args.db.exists():
        print(f"error: {args.db} not found: run make repro first", file=sys.stderr)
        return 2
    from mlflow.tracking import MlflowClient  # lazy: mlflow is slow to import

    from uniexo.tracking.views import runs_view_url

    uri = f"sqlite:///{args.db.resolve()}"
    exp = MlflowClient(tracking_uri=uri).get_experiment_by_name("uniexo")
    with mlflow_server(uri, args.out / ".mlflow-artifacts") as url:
        page = runs_view_url(url, exp.experiment_id)
        shot = screenshot(page, args.out / "mlflow_runs.png", budget_ms=25000, size="1600,900")
    print(f"{page} -> {shot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
