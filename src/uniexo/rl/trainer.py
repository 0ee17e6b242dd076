"""The PPO training loop around rsl_rl's `PPO`: rollout, update, statistics, checkpoints, resume.

rsl_rl's `OnPolicyRunner.learn` is the model: `PPO.act` / `process_env_step` / `compute_returns` /
`update` are called in the same order with rsl_rl's storage, normalisers and distributed
gradient averaging. What this loop adds:

- precision: TF32 matmuls, or bf16 autocast of the network passes (the models end in a float32
  cast, so distributions, ratios and losses stay float32), and torch's fused Adam;
- a check that a recurrent actor's mini-batches hold >= 2 envs (`check_mini_batches`);
- the observation normalisers learn between iterations, not during the rollout (`DeferredNormalization`), after a
  warm-up rollout that fits them before the first update, so the update replays the rollout under the statistics
  its actions were drawn with;
- the replay check of each update (`ReplayMeter`: PPO's importance ratio before its first step, exactly 1 when
  the update replays the rollout's distribution);
- episode statistics kept on the device (rsl_rl's logger reads the done ids back every step, a
  device sync per step), read once per iteration;
- one progress line per iteration (iteration, steps/s, reward, episode length, ETA) and a metrics
  dict per iteration for the caller (MLflow);
- atomic checkpoints every `save_interval` iterations and at the end, holding the algorithm
  (models with their normalisers, optimiser, learning rate), the iteration counter, the RNG
  states, the env's state and the last observation, so `resume` continues an interrupted run
  exactly where it stopped (bit for bit on the CPU).

The loop knows no task: the env is an rsl_rl `VecEnv`; if it has `state_dict()` the checkpoint
holds the env state too.
"""

from __future__ import annotations

import contextlib
import math
import random
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.algorithms import PPO
from tensordict import TensorDict

from uniexo.envs.snapshot import rng_state, set_rng_state
from uniexo.errors import InputError, TimeBudgetReached, check_finite
from uniexo.io import atomic_path, read_checkpoint
from uniexo.rl import distributed
from uniexo.rl.checkpoint import check_classes
from uniexo.rl.config import TrainConfig, rsl_rl_train_cfg

CHECKPOINT_FORMAT = 1


class EpisodeStats:
    """Returns, lengths and terminations of the episodes that end, accumulated on the device."""

    def __init__(self, num_envs: int, device: str):
        z = lambda: torch.zeros(num_envs, device=device)  # noqa: E731
        self.ret, self.len = z(), z()
        self.device = device
        self.clear()

    def clear(self) -> None:
        self.sums = torch.zeros(4, device=self.device)  # return, length, episodes, terminations
        self.step_sums: dict[str, torch.Tensor] = {}
        self.steps = 0

    def add(self, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        self.ret += rewards
        self.len += 1
        done = dones.to(torch.bool)
        time_outs = extras.get("time_outs")
        term = done & ~time_outs.to(torch.bool) if time_outs is not None else done
        d = done.to(self.ret.dtype)
        self.sums += torch.stack([(self.ret * d).sum(), (self.len * d).sum(), d.sum(), term.to(d.dtype).sum()])
        self.ret *= 1.0 - d
        self.len *= 1.0 - d
        for k, v in extras.get("step", {}).items():
            self.step_sums[k] = self.step_sums.get(k, 0.0) + v
        self.steps += 1

    def summary(self) -> dict[str, float]:
        """One device read: means over the episodes that ended (NaN if none did) and per-step means."""
        keys = list(self.step_sums)
        values = torch.cat(
            [
                self.sums,
                torch.stack([self.step_sums[k] for k in keys]) / max(self.steps, 1) if keys else self.sums.new_zeros(0),
            ]
        ).tolist()
        ret, length, episodes, terms = values[:4]
        out = {
            "episodes": episodes,
            "mean_reward": ret / episodes if episodes else math.nan,
            "mean_episode_length": length / episodes if episodes else math.nan,
            "termination_rate": terms / episodes if episodes else math.nan,
        }
        out.update(zip(keys, values[4:]))
        return out

    def state_dict(self) -> dict:
        return {"ret": self.ret.clone(), "len": self.len.clone()}

    def load_state_dict(self, state: dict) -> None:
        self.ret.copy_(state["ret"])
        self.len.copy_(state["len"])


class KlMeter:
    """Mean KL(old || new) over the PPO update's mini-batches. rsl_rl computes it for the adaptive learning
    rate but returns only the losses; wrapping the actor's `get_kl_divergence` records it, on the device
    (read once per iteration). NaN where nothing computed it (a fixed learning-rate schedule)."""

    def __init__(self, actor):
        self.total: torch.Tensor | None = None
        self.count = 0
        inner = actor.get_kl_divergence

        def recording(*args, **kwargs):
            kl = inner(*args, **kwargs)
            value = kl.detach().float().mean()
            self.total = value if self.total is None else self.total + value
            self.count += 1
            return kl

        actor.get_kl_divergence = recording

    def pop(self) -> float:
        value = float(self.total / self.count) if self.count else float("nan")
        self.total, self.count = None, 0
        return value


class ReplayMeter:
    """max |log(pi / pi_old)| over the first mini-batch of each update, i.e. before any optimiser step, where PPO's
    importance ratio is exactly 1 if the update replays the rollout's distribution (same inputs, normaliser, latent
    and precision). Anything else moves the ratio without a gradient step: rsl_rl's empirical normaliser learning
    during the rollout (a pretrained actor therefore freezes its own, `policies.unified.UnifiedModel`
    `freeze_obs_normalization`), a re-sampled latent, a latent not replayed from the saved one. Wraps the storage's
    generators (the first batch's stored log-probabilities) and the actor's `get_output_log_prob` (the next call is
    the update's); a device scalar, read once per iteration; NaN before any update."""

    def __init__(self, alg):
        self.value: torch.Tensor | None = None
        self._old: torch.Tensor | None = None
        for name in ("mini_batch_generator", "recurrent_mini_batch_generator"):
            setattr(alg.storage, name, self._first_batch(getattr(alg.storage, name)))
        inner = alg.actor.get_output_log_prob

        def recording(outputs):
            log_prob = inner(outputs)
            if self._old is not None:  # the first mini-batch's replay ([T, B] or [N]; stored with a trailing 1)
                self.value = (log_prob.detach() - self._old.squeeze(-1)).abs().max()
                self._old = None
            return log_prob

        alg.actor.get_output_log_prob = recording

    def _first_batch(self, generator):
        def wrapped(*args, **kwargs):
            for i, batch in enumerate(generator(*args, **kwargs)):
                if i == 0:
                    self._old = batch.old_actions_log_prob
                yield batch

        return wrapped

    def pop(self) -> float:
        value = float(self.value) if self.value is not None else float("nan")
        self.value = None
        return value


class DeferredNormalization:
    """The actor's and critic's empirical observation normalisers learn from each rollout after its PPO update
    instead of at every rollout step.

    rsl_rl's `PPO.process_env_step` updates them after every env step, so the update evaluates the stored actions
    under other input statistics than they were drawn with: from a fresh normaliser (mean 0, std 1) the first
    updates' KL was 29.5, 5.5, 0.9 on the imitation task, and the adaptive schedule (lr / 1.5 per mini-batch while
    KL > 2 x target) reached its 1e-5 floor inside the first iteration and never left it. Deferred, the update
    replays the rollout exactly (`ReplayMeter` reads 0) and the KL measures the optimiser's steps alone. The
    normalisers learn from the rollout's stored observations (those the actions were drawn on, where rsl_rl's
    saw the post-step ones: the same samples but the first and the last) in one batch: the running mean and
    variance are those of per-step batches up to rounding.

    `warm_up` fits them on one rollout of the untrained policy before the first update (rl_games seeds its
    normaliser with about one epoch of samples for the same reason): without it the first rollout is drawn on raw
    inputs (forces in N, lengths in m) and the second on normalised ones. A model whose normaliser does not learn
    (a frozen one: `policies.unified` `freeze_obs_normalization`, the co-adaptation actor) is left as it is."""

    def __init__(self, alg):
        self.updates = []
        for model in (alg.actor, alg.critic):
            self.updates.append(model.update_normalization)
            model.update_normalization = lambda obs: None  # rsl_rl's per-step call does nothing now

    def learn(self, obs: TensorDict) -> None:
        """Learn from a batch of observations ([N, ...] or [T, N, ...])."""
        if obs.batch_dims > 1:
            obs = obs.flatten(0, obs.batch_dims - 1)
        for update in self.updates:
            update(obs)


def check_mini_batches(alg, num_envs: int, num_steps: int, where: str) -> None:
    """Each mini-batch must hold >= 2 samples along the batch axis. rsl_rl's PPO takes the ratio as
    exp(log_prob - torch.squeeze(old_log_prob)): a recurrent mini-batch of ONE env has old log-probabilities of
    shape [T, 1, 1], squeezed to [T] against [T, 1], which broadcasts to a [T, T] matrix of ratios between
    different steps (exp of differences of summed 80-dim log-densities: surrogate losses of 1e3-1e9). The
    configuration avoids it (fewer mini-batches); this makes the bad one an error instead of silent garbage."""
    mb = alg.num_mini_batches
    recurrent = alg.actor.is_recurrent or alg.critic.is_recurrent
    per_batch = num_envs // mb if recurrent else num_envs * num_steps // mb
    if per_batch < 2:
        unit = "envs (a recurrent actor's mini-batches split the envs)" if recurrent else "samples"
        raise InputError(
            where,
            f"{num_envs} envs x {num_steps} steps in {mb} mini-batches: {per_batch} {unit} "
            f"per mini-batch; rsl_rl's PPO needs >= 2 (its ratio squeezes the batch axis)",
            field="ppo.num_mini_batches",
        )


class PpoTrainer:
    """Trains an rsl_rl actor-critic with PPO on `env`; see the module docstring."""

    def __init__(
        self,
        env,
        cfg: TrainConfig,
        device: str,
        seed: int = 0,
        name: str = "train",
        log_metrics: "Callable[[dict[str, float], int], None] | None" = None,
        echo: Callable[[str], None] = print,
        actor: dict | None = None,
        critic_warmup_iterations: int = 0,
        on_iteration: "Callable[[PpoTrainer], dict[str, float]] | None" = None,
    ):
        """`actor`: a policy checkpoint (`rl.checkpoint`) to start the actor from (its class, sizes, observation
        groups and weights; e.g. the distilled student for fine-tuning) instead of a fresh `cfg.actor`.
        `critic_warmup_iterations`: the first iterations update the critic only (actor frozen, learning rate fixed),
        so a fresh critic does not push a pretrained actor around with random advantages.
        `on_iteration(trainer)`: called after each iteration; the metrics it returns join that iteration's (a stage's
        periodic held-out check)."""
        cfg.validate()
        self.dist, device = distributed.init(device)
        self.env, self.cfg, self.device, self.seed, self.name = env, cfg, device, seed, name
        self.log_metrics = log_metrics
        self.echo = echo if self.dist.is_main else (lambda _msg: None)
        _seed_everything(seed + self.dist.rank)
        _set_precision(cfg.precision)
        self.train_cfg = rsl_rl_train_cfg(cfg, seed)
        self.train_cfg["multi_gpu"] = self.dist.multi_gpu_cfg()
        if actor is not None:
            check_classes(actor, "actor")  # rsl_rl resolves the names below: allow-listed classes only
            kwargs = dict(actor["model_kwargs"])
            kwargs["distribution_cfg"] = dict(kwargs["distribution_cfg"])
            self.train_cfg["actor"] = {"class_name": actor["model_class"], **kwargs}
            self.train_cfg["obs_groups"]["actor"] = list(actor["obs_groups"]["actor"])
        self.critic_warmup_iterations = critic_warmup_iterations
        self.on_iteration = on_iteration
        obs = env.get_observations().to(device)
        self.alg = PPO.construct_algorithm(obs, env, self.train_cfg, device)
        if actor is not None:
            self.alg.actor.load_state_dict(actor["actor_state_dict"])
        check_mini_batches(self.alg, env.num_envs, cfg.num_steps_per_env, name)
        self.kl = KlMeter(self.alg.actor)
        self.replay = ReplayMeter(self.alg)
        self.normalization = DeferredNormalization(self.alg)
        self.normalizer_warmed = False  # a resumed run's normalisers are warm (`load`)
        if cfg.fused_optimizer and str(device).startswith("cuda"):
            params = [p for g in self.alg.optimizer.param_groups for p in g["params"]]
            self.alg.optimizer = torch.optim.Adam(params, lr=self.alg.learning_rate, fused=True)
        if cfg.compile:
            compile_models(self.alg)
        self.obs = obs
        self.iteration = 0  # iterations completed
        self.stats = EpisodeStats(env.num_envs, device)
        self.history: list[dict[str, float]] = []
        self.total_steps = 0
        self.run_identity: dict | None = None  # what defines the run (`rl.resume`), saved with the state
        if self.dist.is_distributed:
            self.alg.broadcast_parameters()

    # -- the loop -------------------------------------------------------------------------------

    def autocast(self):
        if self.cfg.precision == "bf16":
            return torch.autocast(device_type=torch.device(self.device).type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def learn(self, iterations: int | None = None, checkpoint_dir: str | Path | None = None) -> list[dict[str, float]]:
        """Run until `iterations` in total (default `cfg.iterations`) are done; returns the per-iteration metrics."""
        total = self.cfg.iterations if iterations is None else iterations
        start_it, t_start = self.iteration, time.perf_counter()
        budget_s = None if self.cfg.max_minutes is None else 60.0 * self.cfg.max_minutes
        self.alg.train_mode()
        batch = self.cfg.num_steps_per_env * self.env.num_envs * self.dist.world_size
        if self.iteration < total and not self.normalizer_warmed:
            self._warm_up_normalization()
            self.total_steps += batch
        while self.iteration < total:
            t0 = time.perf_counter()
            self.stats.clear()
            with torch.inference_mode(), self.autocast():
                obs = self.obs
                for step in range(self.cfg.num_steps_per_env):
                    try:
                        actions = self.alg.act(obs)
                    except ValueError:  # torch's distribution check on a NaN mean or std says nothing of NaN
                        check_finite(
                            self.name,
                            f"iteration {self.iteration + 1}, step {step}",
                            observations=list(obs.values()),
                            actor=self.alg.actor.parameters(),
                        )
                        raise
                    obs, rewards, dones, extras = self.env.step(actions.to(self.env.device))
                    obs, rewards, dones = obs.to(self.device), rewards.to(self.device), dones.to(self.device)
                    self.alg.process_env_step(obs, rewards, dones, extras)
                    self.stats.add(rewards, dones, extras)
                self.alg.compute_returns(obs)
            self.obs = obs
            storage = self.alg.storage  # the check reads device values back: it also waits for the rollout (t1)
            check_finite(
                self.name,
                f"iteration {self.iteration + 1} (rollout)",  # the cause first: inputs, then
                observations=list(storage.observations.values()),
                actions=storage.actions,  # what follows
                rewards=storage.rewards,
            )
            t1 = time.perf_counter()
            with self.autocast(), self._critic_only(self.iteration < self.critic_warmup_iterations):
                losses = self.alg.update()
            with torch.inference_mode():
                self.normalization.learn(self.alg.storage.observations)  # the next rollout acts under what this saw
            check_finite(
                self.name,
                f"iteration {self.iteration + 1} (update)",
                **{f"loss {k}": float(v) for k, v in losses.items()},
                actor=self.alg.actor.parameters(),
            )
            _sync(self.device)
            t2 = time.perf_counter()
            self.iteration += 1
            self.total_steps += batch
            m = self.stats.summary()
            m.update({f"loss/{k}": v for k, v in losses.items()})
            m["kl"] = self.kl.pop()
            m["replay_log_ratio"] = self.replay.pop()
            m["explained_variance"] = explained_variance(self.alg.storage)
            m.update(
                {
                    "learning_rate": self.alg.learning_rate,
                    "action_std": float(self.alg.get_policy().output_std.mean().detach()),
                    "steps_per_s": batch / (t2 - t0),
                    "rollout_s": t1 - t0,
                    "update_s": t2 - t1,
                    "total_steps": self.total_steps,
                    "iteration": self.iteration,
                }
            )
            if self.on_iteration is not None:
                m.update(self.on_iteration(self))
            self.history.append(m)
            done = self.iteration - start_it
            eta = (time.perf_counter() - t_start) / done * (total - self.iteration)
            self.echo(
                f"[{self.name}] it {self.iteration}/{total} | {m['steps_per_s']:,.0f} steps/s "
                f"(rollout {m['rollout_s']:.2f} s, update {m['update_s']:.2f} s) | {episode_progress(self.history)} "
                f"| ETA {_hms(eta)}"
            )
            if self.log_metrics is not None and self.dist.is_main:
                self.log_metrics(m, self.iteration)
            if (
                checkpoint_dir is not None
                and self.dist.is_main
                and (self.iteration % self.cfg.save_interval == 0 or self.iteration == total)
            ):
                self.save(Path(checkpoint_dir) / "last.pt")
            spent = time.perf_counter() - t_start
            if budget_s is not None and self.iteration < total and spent + spent / done > budget_s:
                self._stop_for_budget(total, checkpoint_dir)  # the next iteration would run past the budget
        return self.history

    def _warm_up_normalization(self) -> None:
        """One rollout of the untrained policy, stored nowhere, that the normalisers learn from (see
        `DeferredNormalization`); the env goes on from where it ends (its episodes continue)."""
        with torch.inference_mode(), self.autocast():
            obs = self.obs
            for _ in range(self.cfg.num_steps_per_env):
                actions = self.alg.actor(obs, stochastic_output=True)
                obs, _rewards, dones, _extras = self.env.step(actions.to(self.env.device))
                obs, dones = obs.to(self.device), dones.to(self.device)
                self.alg.actor.reset(dones)
                self.alg.critic.reset(dones)
                self.normalization.learn(obs)
        check_finite(  # a NaN observation would poison the normalisers for the whole run
            self.name,
            "observation-normaliser warm-up",
            normalizers=[*self.alg.actor.buffers(), *self.alg.critic.buffers()],
        )
        self.obs = obs
        self.normalizer_warmed = True  # each rank keeps its own normalisers, as rsl_rl's do

    def _stop_for_budget(self, total: int, checkpoint_dir: str | Path | None) -> None:
        state = Path(checkpoint_dir) / "last.pt" if checkpoint_dir is not None else None
        if state is not None and self.dist.is_main:
            self.save(state)
        self.echo(f"[{self.name}] time budget of {self.cfg.max_minutes:g} min reached at iteration {self.iteration}")
        raise TimeBudgetReached(self.name, self.iteration, total, str(state))

    @contextlib.contextmanager
    def _critic_only(self, active: bool):
        """Freeze the actor and the adaptive learning rate (the KL of a frozen actor is 0) for one update."""
        if not active:
            yield
            return
        params = list(self.alg.actor.parameters())
        schedule, self.alg.schedule = self.alg.schedule, "fixed"
        for p in params:
            p.requires_grad_(False)
        try:
            yield
        finally:
            self.alg.schedule = schedule
            for p in params:
                p.requires_grad_(True)

    # -- checkpoints ------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        state = {
            "format": CHECKPOINT_FORMAT,
            "iteration": self.iteration,
            "total_steps": self.total_steps,
            "alg": self.alg.save(),
            "learning_rate": self.alg.learning_rate,
            "rng": rng_state(),
            "obs": {k: v.clone() for k, v in self.obs.items()},
            "stats": self.stats.state_dict(),
            "history": list(self.history),
            "config": asdict(self.cfg),
            "seed": self.seed,
            "obs_groups": self.train_cfg["obs_groups"],
            "actor_hidden": self.alg.actor.get_hidden_state(),  # a recurrent actor's carried state (e.g. z_{t-1})
            "run_identity": self.run_identity,
            "normalizer_warmed": self.normalizer_warmed,
        }
        if hasattr(self.env, "state_dict"):
            state["env"] = self.env.state_dict()
        return state

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            torch.save(self.state_dict(), tmp)
        return path

    def read_state(self, path: str | Path) -> dict[str, Any]:
        """A checkpoint written by `save`, read once (tensors and plain data only) and its format checked; its
        `run_identity` says which run it belongs to (`rl.resume`)."""
        state = read_checkpoint(path, self.device, what="training state")
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
            found = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise ValueError(f"{path}: not a uniexo training checkpoint (format {found!r})")
        return state

    def load(self, path: str | Path, state: dict[str, Any] | None = None) -> None:
        """Restore a checkpoint written by `save` (resume): models, optimiser, RNG, env, counters. `state`: the
        file's contents when the caller has read them already (`read_state`)."""
        state = self.read_state(path) if state is None else state
        self.alg.load(state["alg"], None, strict=True)
        self.alg.learning_rate = state["learning_rate"]
        self.iteration, self.total_steps = state["iteration"], state["total_steps"]
        self.history = list(state["history"])
        if "env" in state and hasattr(self.env, "load_state_dict"):
            self.env.load_state_dict(state["env"])
        self.obs = TensorDict({k: v.to(self.device) for k, v in state["obs"].items()}, batch_size=[self.env.num_envs])
        self.stats.load_state_dict(state["stats"])
        self.normalizer_warmed = bool(state.get("normalizer_warmed", True))
        hidden = state.get("actor_hidden")
        if hidden is not None:
            self.alg.actor.reset(hidden_state=hidden.to(self.device).clone())
        set_rng_state(state["rng"])


def explained_variance(storage) -> float:
    """1 - Var(returns - values) / Var(returns) over the rollout: how much of the return the critic predicted
    (1: all, 0: no better than the mean, < 0: worse). NaN for constant returns."""
    returns, values = storage.returns.flatten(), storage.values.flatten()
    var = float(returns.var())
    return 1.0 - float((returns - values).var()) / var if var > 0 else math.nan


def compile_models(alg) -> None:
    """torch.compile each network's layer stacks in place (`nn.Module.compile`: state-dict keys unchanged, so a
    compiled run's checkpoints load anywhere): the expert's `mlp`, the unified policy's `encoder` and `decoder`.
    Only those: the normaliser updates its statistics and the distribution samples, which a graph would only
    break around."""
    for model in (alg.actor, alg.critic):
        for stack in model.children():
            if isinstance(stack, torch.nn.Sequential):
                stack.compile()


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _set_precision(precision: str) -> None:
    tf32 = precision in ("tf32", "bf16")
    torch.backends.cuda.matmul.allow_tf32 = tf32
    torch.backends.cudnn.allow_tf32 = tf32


def _sync(device: str) -> None:
    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


def episode_progress(history: list[dict[str, float]], window: int = 100) -> str:
    """The progress line's episode part: running means over the last `window` or more episodes that ended (as
    rsl_rl's 100-episode buffers), weighted by each iteration's count; no NaN before the first one ends."""
    episodes = reward = length = terms = 0.0
    for m in reversed(history):
        n = m.get("episodes", 0.0)
        if n:
            episodes += n
            reward += n * m["mean_reward"]
            length += n * m["mean_episode_length"]
            terms += n * m["termination_rate"]
        if episodes >= window:
            break
    if not episodes:
        return "no episode finished yet"
    return (
        f"reward {reward / episodes:.3f} | ep len {length / episodes:.1f} | term {terms / episodes:.2f} "
        f"({episodes:.0f} ep)"
    )


def _hms(seconds: float) -> str:
    s = int(max(seconds, 0))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
