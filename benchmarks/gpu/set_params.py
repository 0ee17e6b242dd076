"""Set dotted params in this checkout's params.yaml, as `dvc exp run -S key=value` does (the device has no DVC).

  python benchmarks/gpu/set_params.py profile=fast train_expert.max_minutes=8 data.source=/tmp/cmu_more

Values are YAML (`8` is a number, `null` is None). The result is validated by the pipeline's own loader before it
is written, so a bad key fails here with the params error a stage would give.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))


def main(argv: list[str]) -> None:
    import tempfile

    import yaml

    from uniexo.config import load_config, set_dotted

    path = ROOT / "params.yaml"
    raw = yaml.safe_load(path.read_text())
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep:
            raise SystemExit(f"set_params: expected KEY=VALUE, got {arg!r}")
        set_dotted(raw, key, yaml.safe_load(value))
    text = yaml.safe_dump(raw, sort_keys=False)
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", dir=ROOT, delete=False) as f:
        f.write(text)
    try:
        load_config(f.name)  # refuses what a stage would refuse
        Path(f.name).replace(path)
    finally:
        Path(f.name).unlink(missing_ok=True)
    print(f"params.yaml: {' '.join(argv)}")


if __name__ == "__main__":
    main(sys.argv[1:])
