"""What co-adaptation writes: each actor in the format its consumers load, and the shared critic.

- `human.pt`: the human actor as a policy checkpoint (`rl.checkpoint`, the class and kwargs of the
  fine-tuned policy it started from), loadable with `load_actor` like `finetune`'s model;
- `exo.pt`: the exo actor's mean, i.e. the controller the device runs, in the one exo-controller format
  (`policies.exo_controller.save_checkpoint`, tau_max of the stage), which the export stage bundles;
- `critic.pt`: the shared critic's weights with the class, kwargs and observation groups that build it.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

import torch

from uniexo.io import atomic_path
from uniexo.policies.exo_controller import ExoController, save_checkpoint
from uniexo.rl.checkpoint import save_actor
from uniexo.rl.config import MODEL_CLASS

CRITIC_FORMAT = "uniexo-coadapt-critic/1"


def exo_controller(actor, tau_max: float):
    """The exo actor's network as a standalone `ExoController` (its mean M̂), with the stage's tau_max."""
    net = actor.exo.controller
    out = ExoController(replace(net.cfg, tau_max=float(tau_max)))
    out.load_state_dict({k: v.detach().cpu() for k, v in net.state_dict().items()})
    return out.eval()


def save_outputs(folder: str | Path, trainer, human: dict, predictor, tau_max: float) -> Path:
    """Write human.pt, exo.pt and critic.pt into `folder` atomically (all or nothing).

    `human`: the fine-tuned policy checkpoint the human actor started from; `predictor`: the Stage-1 checkpoint
    (`policies.exo_controller.Checkpoint`), named in the exo checkpoint's metadata.
    """
    actor, critic = trainer.alg.actor, trainer.alg.critic
    counters = {"iteration": trainer.iteration, "total_steps": trainer.total_steps}
    with atomic_path(folder) as tmp:
        tmp.mkdir()
        save_actor(
            tmp / "human.pt",
            actor.human,
            model_class=human["model_class"],
            model_kwargs=human["model_kwargs"],
            obs_groups=human["obs_groups"],
            obs_dims=human["obs_dims"],
            num_actions=human["num_actions"],
            source="coadapt",
            **counters,
        )
        meta = {
            "source": "coadapt",
            "exploration_std": actor.exo_std,
            "predictor_meta": dict(predictor.meta),
            **counters,
        }
        save_checkpoint(tmp / "exo.pt", exo_controller(actor, tau_max), meta=meta)
        state = {
            "format": CRITIC_FORMAT,
            "model_class": MODEL_CLASS,
            "config": asdict(trainer.cfg.critic),
            "obs_groups": list(trainer.train_cfg["obs_groups"]["critic"]),
            "obs_dims": {k: int(v.shape[-1]) for k, v in trainer.obs.items()},
            "critic_state_dict": critic.state_dict(),
            **counters,
        }
        torch.save(state, tmp / "critic.pt")
    return Path(folder)
