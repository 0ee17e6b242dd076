"""The search's best candidate as train_expert settings for `stages.sh` (one line of `set_params.py` arguments).

Reads `fast_profile_search.json` (the search's records), picks the candidate ahead at its last check (real
held-out coverage, then episode length, as `--continue best` does) and sizes `train_expert.iterations` so that
the stage ends inside `--minutes` at the candidate's measured steps/s (a stage stopped by `max_minutes` writes no
outputs; `max_minutes` stays as the guard):

  SET="profile=fast $(python3 benchmarks/gpu/best_candidate.py /tmp/uniexo_search/fast_profile_search.json --minutes 4)"
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))


def best(records: list[dict]) -> str:
    last = {r["config"]: r for r in records}
    return max(last, key=lambda k: (last[k]["heldout_coverage"] or 0, last[k]["mean_episode_length"] or 0))


def main() -> None:
    from fast_profile_search import CANDIDATES, candidate_params

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("records")
    ap.add_argument("--minutes", type=float, required=True, help="training minutes the stage may take")
    ap.add_argument("--config", default=None, help="this candidate instead of the best")
    args = ap.parse_args()
    records = json.loads(Path(args.records).read_text())
    name = args.config or best(records)
    rates = [r["steps_per_s"] for r in records if r["config"] == name and r.get("steps_per_s")]
    _, envs, steps, *_ = CANDIDATES[name]
    iterations = max(1, int(0.75 * args.minutes * 60 * (sum(rates) / len(rates)) / (envs * steps)))
    print(f"best candidate {name}: {iterations} iterations", file=sys.stderr)
    budget = [
        f"train_expert.iterations={iterations}",
        f"train_expert.save_interval={max(1, iterations // 4)}",
        f"train_expert.max_minutes={args.minutes * 2:g}",
    ]
    print(" ".join([*candidate_params(name), *budget]))


if __name__ == "__main__":
    main()
