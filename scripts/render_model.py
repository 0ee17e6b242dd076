"""Render the MyoLeg + hip exoskeleton model into reports/figures/model_<view>.png.

    MUJOCO_GL=osmesa python scripts/render_model.py            # CPU (needs Debian libosmesa6)
    MUJOCO_GL=egl    python scripts/render_model.py            # GPU machine

Options: --out DIR (default reports/figures), --size PIXELS, --no-exo (human-only model).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from uniexo.model.render import select_gl_backend  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "figures")
    parser.add_argument("--size", type=int, default=960)
    parser.add_argument("--no-exo", action="store_true")
    args = parser.parse_args(argv)

    backend = select_gl_backend()
    import mujoco

    from uniexo.model.assembly import ModelConfig, build_model
    from uniexo.model.render import DEFAULT_VIEWS, render_views, save_png, stride_pose

    t0 = time.perf_counter()
    model = build_model(ModelConfig(exo_enabled=not args.no_exo))
    data = mujoco.MjData(model)
    stride_pose(model, data)
    images = render_views(model, data, DEFAULT_VIEWS, width=args.size, height=args.size)
    prefix = "model_noexo_" if args.no_exo else "model_"
    for name, image in images.items():
        path = args.out / f"{prefix}{name}.png"
        save_png(image, path)
        print(f"wrote {path} ({image.shape[1]}x{image.shape[0]}, MUJOCO_GL={backend})")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
