"""rsl_rl's distributed PPO under torchrun, 2 CPU processes with gloo: gradients are all-reduced, so
ranks that see different data end an update with identical parameters."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

WORKER = r"""
import json, sys, torch
sys.path[:0] = [{root!r}, {src!r}]
from tests.rl.fake_env import FakeVecEnv, tiny_config
from uniexo.rl.trainer import PpoTrainer
dist = torch.distributed
rank = int(__import__("os").environ["RANK"])
t = PpoTrainer(FakeVecEnv(seed=100 + rank), tiny_config(iterations=2), "cpu", seed=5, echo=lambda m: None)
before = torch.cat([p.detach().flatten() for p in t.alg.actor.parameters()])
t.learn(2)
after = torch.cat([p.detach().flatten() for p in (*t.alg.actor.parameters(), *t.alg.critic.parameters())])
gathered = [torch.zeros_like(after) for _ in range(2)]
dist.all_gather(gathered, after)
obs = t.env.get_observations()["proprio"]
obs_all = [torch.zeros_like(obs) for _ in range(2)]
dist.all_gather(obs_all, obs)
if rank == 0:
    res = {{"world": t.dist.world_size, "same": bool(torch.equal(gathered[0], gathered[1])),
           "moved": float((after[:before.numel()] - before).abs().max()),
           "data_differ": not torch.equal(obs_all[0], obs_all[1])}}
    print("RESULT " + json.dumps(res))
dist.destroy_process_group()
"""


@pytest.mark.slow
def test_two_gloo_ranks_end_an_update_with_identical_parameters(tmp_path):
    torchrun = shutil.which("torchrun", path=str(Path(sys.executable).parent)) or shutil.which("torchrun")
    if torchrun is None:
        pytest.skip("torchrun not installed beside this python")
    script = tmp_path / "worker.py"
    script.write_text(WORKER.format(root=str(ROOT), src=str(ROOT / "src")))
    out = subprocess.run(
        [torchrun, "--nproc_per_node", "2", "--master_port", "29517", str(script)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("RESULT "))
    res = json.loads(line.removeprefix("RESULT "))
    assert res["world"] == 2
    assert res["data_differ"]  # each rank rolled out its own env
    assert res["moved"] > 0  # the update changed the weights
    assert res["same"]  # ... identically on both ranks: gradients were averaged over the ranks
