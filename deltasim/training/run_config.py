"""The command-line options of `train_agent.py` and how a run's configuration is resolved.

A fresh run takes a preset (chosen from the device unless given) and the overrides; a resumed run reads
everything back from its `config.json`, so only the device, threads, progress bars, the number of epochs and
the budget (and dream / agent) overrides of `BUDGET_FIELDS` can change on resume.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from deltasim.checkpoint import load_checkpoint
from deltasim.config import DeltaIrisConfig, make_config
from deltasim.data import store_marker
from deltasim.data.unlocks import NUM_ACHIEVEMENTS
from deltasim.envs import make_real_env
from deltasim.training.optim import resolve_device


@dataclass
class TrainAgentConfig:
    """Train a Delta-IRIS world model and an agent in its dream, Dyna-style, on a real env."""

    preset: Literal["tiny", "cpu", "paper"] | None = None
    """Sizes and step counts; default `paper` on CUDA, `cpu` otherwise. Ignored with --resume."""
    run_dir: Path | None = None
    """Run directory (default runs/agent-<time>); must not hold a run already (use --resume)."""
    resume: Path | None = None
    """Continue the run in this directory after a stop or a kill (its config.json is used)."""
    agent: str = "native"
    """`native` (the LSTM actor-critic) or `sb3:<Algorithm>` (e.g. sb3:PPO, sb3:A2C) trained in the dream."""
    device: str = "auto"
    """`auto`, `cpu`, `cuda`, `cuda:1`, ..."""
    epochs: int | None = None
    """Override the preset's number of epochs (with --resume: extend or shorten the run)."""
    env: str = "crafter"
    """Real env name."""
    env_length: int | None = None
    """Override the episode length limit of the real envs."""
    seed: int = 0
    """Seed of models, sampler, envs and policies."""
    threads: int | None = None
    """torch intra-op threads (default: the cores not busy with other work; see the README's "Threads" note)."""
    progress: bool = True
    """Show progress bars."""
    collect_steps_first_epoch: int | None = None
    """Budget override: real steps collected in epoch 1 (random policy; preset cpu: 5000)."""
    collect_steps: int | None = None
    """Budget override: real steps collected in each later epoch (preset cpu: 1000)."""
    tokenizer_steps_first_epoch: int | None = None
    """Budget override: tokenizer updates in epoch 1 (preset cpu: 600)."""
    tokenizer_steps: int | None = None
    """Budget override: tokenizer updates in each later epoch (preset cpu: 100)."""
    world_model_steps_first_epoch: int | None = None
    """Budget override: world-model updates in epoch 1 (preset cpu: 600)."""
    world_model_steps: int | None = None
    """Budget override: world-model updates in each later epoch (preset cpu: 100)."""
    agent_updates: int | None = None
    """Budget override: actor-critic updates in the dream per epoch (preset cpu: 30)."""
    agent_batch: int | None = None
    """Budget override: imagined rollouts per actor-critic update (`ActorCriticConfig.batch_size`; preset cpu: 16,
    paper: 86)."""
    agent_horizon: int | None = None
    """Agent override: imagined steps per actor-critic rollout (`ActorCriticConfig.horizon`; presets: 15, the
    paper's Crafter value). Longer rollouts reach delayed pay (waking up takes ~11 sleeping steps per missing
    energy point) at a cost per update about proportional to the horizon."""
    agent_world_model_burn_in: int | None = None
    """Agent override, beyond the paper: real transitions the dream's world model reads at each imagination start
    (`ActorCriticConfig.world_model_burn_in`; default: the LSTMs' `burn_in`, 5), at least that and less than the
    world model's context; the LSTMs burn in on the last 5 of them."""
    collect_epsilon: float | None = None
    """Budget override: per-env probability of a uniform random action while the agent collects real
    experience (`DynaConfig.epsilon`; presets: 0.01); at most 1."""
    collect_burst_length: int | None = None
    """Collection override, beyond the paper: runs of this many uniform random actions interrupt the collecting
    agent (`DynaConfig.burst_length`, with --collect-burst-rate; presets: 0, none)."""
    collect_burst_rate: float | None = None
    """Collection override: per-env and step probability of starting a random burst (`DynaConfig.burst_rate`;
    presets: 0); at most 1. A rate of 1/L with --collect-burst-length L makes about half the actions random."""
    collect_fight_prob: float | None = None
    """Collection override, beyond the paper (Crafter): probability that the collecting agent fights a zombie
    next to it (`DynaConfig.fight_prob`, `deltasim.data.zombie_fights`; presets: 0); at most 1."""
    collect_craft_prob: float | None = None
    """Collection override, beyond the paper (Crafter): per-step probability that the collecting agent makes a
    wood tool where the game allows it (`DynaConfig.craft_prob`, `deltasim.data.tool_crafts`; presets: 0); at
    most 1."""
    entropy_weight: float | None = None
    """Agent override: weight of the policy-entropy bonus (`ActorCriticConfig.entropy_weight`; presets: 0.001)."""
    sb3_ent_coef: float | None = None
    """Agent override for `sb3:<Algorithm>` agents that take one: SB3's `ent_coef`, the entropy bonus
    (`DynaConfig.sb3_entropy_coef`; presets: the algorithm's default, 0 for PPO)."""
    sb3_dream_horizon: int | None = None
    """Agent override for `sb3:<Algorithm>` agents: imagined steps before a dream episode is cut (truncated)
    and restarted from a fresh real start (`DynaConfig.sb3_dream_horizon`; presets: cpu 50, tiny 8)."""
    sb3_n_steps: int | None = None
    """Agent override for on-policy `sb3:<Algorithm>` agents (PPO, A2C): imagined steps per dream env between
    updates (`DynaConfig.sb3_n_steps`; presets: cpu 32, tiny 32)."""
    sb3_batch_size: int | None = None
    """Agent override for `sb3:<Algorithm>` agents that take one: SB3's minibatch size
    (`DynaConfig.sb3_batch_size`; presets: cpu 64, tiny 32)."""
    agent_starts_newest: int | None = None
    """Agent override, beyond the paper: imagination starts only from the newest N episodes of the run's store
    (`ActorCriticConfig.starts_newest_episodes`; 0 = all, the presets)."""
    agent_late_fraction: float | None = None
    """Agent override, beyond the paper: share of each batch of imagination starts at episode steps >=
    `--agent-late-from` (`ActorCriticConfig.late_start_fraction`; presets: 0); at most 1."""
    agent_late_from: int | None = None
    """Agent override: first episode step of a late start (`ActorCriticConfig.late_start_step`; presets: 150)."""
    event_fraction: float | None = None
    """World-model override, beyond the paper: share of each world-model batch centred on a recorded unlock or
    episode end (`SamplerConfig.event_fraction`; presets: 0); at most 1."""
    eval_every: int | None = None
    """Budget override: evaluate in the real test envs every this many epochs (preset cpu: 2)."""
    eval_episodes: int | None = None
    """Budget override: real test episodes per evaluation (preset cpu: 8)."""
    keep_every: int | None = None
    """Run override: also keep every this many epochs' checkpoint (and the last one) as
    `<run_dir>/epoch_NNNN.safetensors` (`DynaConfig.keep_every`; presets: 0 = only `latest.safetensors`)."""
    imagined_gain_floor: float | None = None
    """Dream override: imagined positive rewards below this are paid as 0 (`WorldModelConfig.imagined_gain_floor`;
    presets: 0, the paper's mean reward)."""
    achievement_memory: bool = False
    """Crafter, beyond the paper: the world model tracks the achievements unlocked so far, so the dream pays each
    unlock once per episode (`WorldModelConfig.num_achievements` = 22; with --init-from a checkpoint without it,
    its world model gains a fresh memory)."""
    unlock_targets: Literal["first", "every"] | None = None
    """With achievement memory: what the unlock head learns, each first unlock (`first`) or every step an
    achievement's count rose (`every`, beyond the paper; `WorldModelConfig.unlock_targets`); default: the
    preset's or the --init-from checkpoint's (`first`)."""
    agent_unlocked_input: bool = False
    """Beyond the paper: the agent also reads the achievements its episode has unlocked so far (native:
    `ActorCriticConfig.unlocked_input`, a warm-started agent gains the input at zero; sb3:
    `DynaConfig.sb3_unlocked_input`, a dict observation and `MultiInputPolicy`), which needs a world model with
    achievement memory (--achievement-memory or an --init-from checkpoint that has one). Fresh runs only."""
    init_from: Path | None = None
    """Warm start from this checkpoint: its model config (instead of a preset) and its tokenizer, world-model
    and (native agent) actor-critic weights. Every epoch, the first included, then collects with the agent and
    uses the per-epoch budgets (the first-epoch ones are for a run from scratch)."""
    init_store: Path | None = None
    """Copy the complete train episodes of this episode store into the run's store before epoch 1 (e.g. the
    data the --init-from checkpoint was trained on)."""


BUDGET_FIELDS = {  # option -> (config section, field, smallest value allowed)
    "collect_steps_first_epoch": ("dyna", "collect_steps_first_epoch", 0),
    "collect_steps": ("dyna", "collect_steps_per_epoch", 0),
    "tokenizer_steps_first_epoch": ("tokenizer_optim", "steps_first_epoch", 0),
    "tokenizer_steps": ("tokenizer_optim", "steps_per_epoch", 0),
    "world_model_steps_first_epoch": ("world_model_optim", "steps_first_epoch", 0),
    "world_model_steps": ("world_model_optim", "steps_per_epoch", 0),
    "agent_updates": ("actor_critic", "steps_per_epoch", 0),
    "agent_batch": ("actor_critic", "batch_size", 1),
    "agent_horizon": ("actor_critic", "horizon", 1),
    "agent_world_model_burn_in": ("actor_critic", "world_model_burn_in", 1),
    "collect_epsilon": ("dyna", "epsilon", 0),
    "collect_burst_length": ("dyna", "burst_length", 0),
    "collect_burst_rate": ("dyna", "burst_rate", 0),
    "collect_fight_prob": ("dyna", "fight_prob", 0),
    "collect_craft_prob": ("dyna", "craft_prob", 0),
    "entropy_weight": ("actor_critic", "entropy_weight", 0),
    "sb3_ent_coef": ("dyna", "sb3_entropy_coef", 0),
    "sb3_dream_horizon": ("dyna", "sb3_dream_horizon", 1),
    "sb3_n_steps": ("dyna", "sb3_n_steps", 1),
    "sb3_batch_size": ("dyna", "sb3_batch_size", 1),
    "agent_starts_newest": ("actor_critic", "starts_newest_episodes", 0),
    "agent_late_fraction": ("actor_critic", "late_start_fraction", 0),
    "agent_late_from": ("actor_critic", "late_start_step", 1),
    "event_fraction": ("sampler", "event_fraction", 0),
    "eval_every": ("dyna", "eval_every", 1),
    "eval_episodes": ("dyna", "eval_episodes", 1),
    "keep_every": ("dyna", "keep_every", 0),
    "imagined_gain_floor": ("world_model", "imagined_gain_floor", 0),
}
"""The budget (and dream) options of `TrainAgentConfig`, the config fields they set (fresh runs and resumes
alike) and their smallest allowed value."""


def apply_budget(options: TrainAgentConfig, config: DeltaIrisConfig) -> None:
    """Write the budget overrides that are set into `config`; ValueError for one below its smallest value."""
    for name, (section, field_name, least) in BUDGET_FIELDS.items():
        value = getattr(options, name)
        if value is None:
            continue
        if value < least:
            raise ValueError(f"--{name.replace('_', '-')} must be >= {least}, got {value}")
        if name in ("collect_epsilon", "collect_burst_rate", "event_fraction", "agent_late_fraction",
                    "collect_fight_prob", "collect_craft_prob") and value > 1:
            raise ValueError(f"--{name.replace('_', '-')} is a fraction, at most 1, got {value}")
        setattr(getattr(config, section), field_name, value)
    if (config.dyna.burst_length > 0) != (config.dyna.burst_rate > 0):
        raise ValueError(
            "--collect-burst-length and --collect-burst-rate go together: set both above 0, or neither, got "
            f"{config.dyna.burst_length} and {config.dyna.burst_rate}"
        )


def check_agent_spec(spec: str) -> None:
    """ValueError unless `spec` is `native` or `sb3:<Algorithm>` naming an algorithm of stable_baselines3."""
    if spec == "native":
        return
    kind, _, algorithm = spec.partition(":")
    if kind != "sb3" or not algorithm:
        raise ValueError(f"unknown agent {spec!r}; use 'native' or 'sb3:<Algorithm>' (e.g. sb3:PPO)")
    from deltasim.training.sb3_agent import sb3_algorithm

    sb3_algorithm(algorithm)


def resolve_run(
    options: TrainAgentConfig, config: DeltaIrisConfig | None = None
) -> tuple[TrainAgentConfig, DeltaIrisConfig, Path, bool]:
    """(options, model config, run dir, resuming) from the command line, or from the run's config.json.

    A fresh run uses `config` when given (programmatic use), else the preset; the env's action count and
    the `epochs` / `env_length` overrides are applied either way."""
    for name in ("epochs", "env_length", "threads"):
        value = getattr(options, name)
        if value is not None and value < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1, got {value}")
    if options.resume is not None:
        path = options.resume / "config.json"
        if not path.is_file():
            raise ValueError(
                f"--resume {options.resume}: no config.json there, so it is not a train_agent.py run"
            )
        try:
            saved = json.loads(path.read_text())
            run = dict(saved["run"])
            config = DeltaIrisConfig.from_json(json.dumps(saved["model"]))
        except (ValueError, KeyError, TypeError) as err:
            raise ValueError(f"--resume {options.resume}: {path} is malformed ({type(err).__name__}: {err})") from None
        for key in ("device", "threads", "progress"):
            run[key] = getattr(options, key)
        run.update(resume=str(options.resume), run_dir=str(options.resume))
        if options.epochs is not None:
            config.dyna.epochs = options.epochs
        apply_budget(options, config)
        for name in BUDGET_FIELDS:  # what the resumed run uses from now on is in its config, not here
            run[name] = getattr(options, name)
        run = TrainAgentConfig(
            **{k: Path(v) if k in ("run_dir", "resume") and v else v for k, v in run.items()}
        )
        return run, config, options.resume, True
    check_agent_spec(options.agent)
    run_dir = options.run_dir or Path("runs") / time.strftime("agent-%Y%m%d-%H%M%S")
    if (run_dir / "config.json").exists():
        raise ValueError(f"{run_dir} already holds a run; continue it with --resume {run_dir}")
    device = resolve_device(options.device)
    if options.init_from is not None:
        if options.preset is not None or config is not None:
            raise ValueError("--init-from takes the model config from the checkpoint: drop --preset")
        config = load_checkpoint(options.init_from).config
        if config.env_id != options.env:
            raise ValueError(f"--init-from {options.init_from}: a {config.env_id!r} checkpoint, not {options.env!r}")
        config.tokenizer.frozen_encoder = False  # a world-model stage's fine-tuning option: the loop trains it all
    if options.init_store is not None and not (options.init_store / store_marker.MARKER).is_file():
        raise ValueError(f"--init-store {options.init_store}: not an episode store (no {store_marker.MARKER})")
    if config is None:
        config = make_config(
            options.preset or ("paper" if device.type == "cuda" else "cpu"), env_id=options.env
        )
    config = DeltaIrisConfig.from_json(config.to_json())  # a private copy
    config.env_id = options.env
    env = make_real_env(options.env)
    num_actions = int(env.action_space.n)
    env.close()
    config.tokenizer.num_actions = config.world_model.num_actions = config.actor_critic.num_actions = (
        num_actions
    )
    if options.agent != "native":
        from deltasim.training.sb3_agent import check_discrete_actions

        check_discrete_actions(options.agent.partition(":")[2], num_actions)
    if options.epochs is not None:
        config.dyna.epochs = options.epochs
    if options.env_length is not None:
        config.dyna.env_length = options.env_length
    if options.achievement_memory:
        if options.env != "crafter":
            raise ValueError(f"--achievement-memory is for Crafter, not {options.env!r}")
        config.world_model.num_achievements = NUM_ACHIEVEMENTS
    if options.unlock_targets is not None:
        if config.world_model.num_achievements == 0:
            raise ValueError("--unlock-targets is for a world model with achievement memory (--achievement-memory, "
                             "or an --init-from checkpoint with one)")
        config.world_model.unlock_targets = options.unlock_targets
    if options.agent_unlocked_input:
        if config.world_model.num_achievements == 0:
            raise ValueError("--agent-unlocked-input needs a world model with achievement memory "
                             "(--achievement-memory, or an --init-from checkpoint with one)")
        if options.agent == "native":
            config.actor_critic.unlocked_input = config.world_model.num_achievements
        else:  # sb3:<Algorithm>: {"image", "unlocked"} observations and MultiInputPolicy
            config.dyna.sb3_unlocked_input = True
    apply_budget(options, config)
    return dataclasses.replace(options, run_dir=run_dir), config, run_dir, False
