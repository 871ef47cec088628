"""Configs of the learning: per-component optimisation, segment sampling, the actor-critic and the Dyna loop."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from deltasim.config.models import CRAFTER_NUM_ACTIONS, ConvNetConfig


@dataclass
class OptimConfig:
    """Optimisation of one component."""

    steps_first_epoch: int = 5000
    """Updates in the first epoch (or in a standalone `train_world_model.py` run)."""
    steps_per_epoch: int = 500
    """Updates in each later epoch of the Dyna loop."""
    batch_size: int = 32
    """Segments per batch."""
    seq_len: int = 21
    """Frames per segment."""
    lr: float = 1e-4
    """AdamW learning rate."""
    warmup_steps: int = 0
    """Updates over which the learning rate rises linearly from lr / warmup_steps to lr (0: none)."""
    cooldown_fraction: float = 0.0
    """Fraction of a run's planned updates, at its end, over which the learning rate falls linearly towards 0
    (a warm-up / constant / cool-down schedule); used where the run's length is known
    (`train_world_model.py`). 0: constant after the warm-up."""
    weight_decay: float = 0.01
    """Weight decay, applied to Linear weights only."""
    grad_clip: float = 10.0
    """Gradient-norm clip."""


@dataclass
class SamplerConfig:
    """Count-based segment sampling (facts sheet 5.3)."""

    alpha: float = 5.0
    """Priority exponent: P(episode) proportional to (1 / (1 + visits)) ** alpha."""
    event_fraction: float = 0.0
    """Beyond the paper: share of each world-model batch's segments that hold a recorded event (an achievement
    unlock or an episode's end) at a uniform position, kinds balanced by the square root of their counts
    (`deltasim.data.event_index`), so that the reward, unlock and termination heads see rare kinds (Crafter's
    first table: ~1 step in 6 000) many times; the rest of the batch is drawn as the paper does. 0: the paper."""


@dataclass
class ActorCriticConfig:
    """The actor-critic network and its learning in imagination (Crafter values of the reference)."""

    num_actions: int = CRAFTER_NUM_ACTIONS
    """Size of the discrete action space A."""
    encoder: ConvNetConfig = field(default_factory=lambda: ConvNetConfig(channels=32))
    """Frame CNN: half the tokenizer width (32, 32, 64, 64, 128 channels) in the paper."""
    encoder_latent_dim: int = 16
    """Channels of the CNN's 8x8 output map; the LSTM reads 8*8*latent = 1024 features."""
    lstm_dim: int = 512
    """Hidden (and cell) size of the LSTMCell."""
    critic: Literal["two_hot", "scalar"] = "two_hot"
    """`two_hot`: 255-bin categorical over symlog values, CE loss (Crafter); `scalar`: one output, MSE (Atari)."""
    value_bins: int = 255
    """Two-hot buckets of the critic."""
    value_range: tuple[float, float] = (-20.0, 20.0)
    """Bucket range of the critic, in symlog space."""
    gamma: float = 0.997
    """Discount factor (Atari: 0.995)."""
    lam: float = 0.95
    """lambda of the lambda-returns."""
    entropy_weight: float = 0.001
    """Weight of the entropy bonus (Atari: 0.002)."""
    tau: float = 0.995
    """Polyak factor of the target network: target <- tau * target + (1 - tau) * online."""
    horizon: int = 15
    """Imagined steps per rollout (Atari: 20)."""
    burn_in: int = 5
    """Real frames fed to the LSTMs before imagining (segments of burn_in + 1 frames)."""
    world_model_burn_in: int | None = None
    """Beyond the paper: real transitions the dream's world model is primed with at each imagination start, at
    least `burn_in` (the LSTMs burn in on the last `burn_in` of them); None: `burn_in`, one burn-in for both as in
    the paper. A world model with a longer context (`train_world_model.py --context-blocks`) can then read more of
    the past than the policy does."""
    batch_size: int = 86
    """Imagined rollouts per update (Atari: 64)."""
    lr: float = 1e-4
    """Adam learning rate (no weight decay)."""
    grad_clip: float = 10.0
    """Gradient-norm clip."""
    steps_per_epoch: int = 500
    """Actor-critic updates per epoch of the Dyna loop (Atari: 200)."""
    starts_newest_episodes: int = 0
    """Beyond the paper: imagination starts only from the newest N train episodes of the store (in the Dyna loop,
    the agent's own latest play rather than seeded data of other policies); 0 = every episode (the paper)."""
    late_start_fraction: float = 0.0
    """Beyond the paper: this share of every batch of imagination starts ends at an episode step >=
    `late_start_step` (the rest anywhere), so the agent practises the states that end real Crafter episodes: every
    measured agent dies at the first dusk (~step 180) while uniform starts rarely lie there. 0 = the paper."""
    late_start_step: int = 150
    """First episode step of a late start (Crafter's 300-step day: daylight 1.0 at step 60, 0.47 at 150, 0 at 210;
    zombies per chunk grow from ~1 to ~3 as it darkens)."""
    unlocked_input: int = 0
    """Beyond the paper: the policy also reads the A achievements its episode has unlocked so far (Crafter: 22),
    through a zero-initialised linear map added to the frame features (a warm start first acts as before); in the
    dream the world model's achievement memory supplies them (it must track the same A), in a real env
    `info["achievements_vector"]`. 0 = frames only (the paper)."""
    unlocked_lr_scale: float = 100.0
    """Learning-rate multiplier of that input's weights: they start at zero and must grow to the scale of the
    frame features, which Adam at the base lr takes thousands of updates for (session 12: 150 updates at 1e-4
    moved them by ~1e-3 and changed the policy by a total variation of 0.002)."""

    @property
    def dream_burn_in(self) -> int:
        """Real transitions per imagination start: `world_model_burn_in`, or `burn_in` where that is None."""
        return self.burn_in if self.world_model_burn_in is None else self.world_model_burn_in


@dataclass
class DynaConfig:
    """The epoch loop of `train_agent.py`: collect real steps, train the three components, evaluate (facts 5.1)."""

    epochs: int = 1000
    """Epochs of the whole run (epoch 1 collects at random)."""
    collect_until_epoch: int | None = 991
    """Last epoch that collects real experience (None: every epoch collects)."""
    num_train_envs: int = 16
    """Real envs stepped together during collection."""
    collect_steps_first_epoch: int = 100_000
    """Real steps (all envs together) collected by the random policy in epoch 1."""
    collect_steps_per_epoch: int = 10_000
    """Real steps collected by the current policy in each later epoch."""
    epsilon: float = 0.01
    """Per-env probability of a uniform random action during collection (after epoch 1)."""
    burst_length: int = 0
    """Beyond the paper: length of the runs of uniform random actions that interrupt the agent during collection
    (`deltasim.data.policies.RandomBursts`; 0: no bursts)."""
    burst_rate: float = 0.0
    """Per-env and step probability that the collecting agent starts a random burst of `burst_length` actions."""
    fight_prob: float = 0.0
    """Beyond the paper (Crafter): probability that the collecting agent fights a zombie that stands next to it
    (`deltasim.data.zombie_fights.ZombieFights`), so the world model sees zombies killed; 0: never."""
    fight_steps: int = 12
    """Longest fight of `fight_prob` in steps (five bare-handed hits kill a zombie)."""
    craft_prob: float = 0.0
    """Beyond the paper (Crafter): per-step probability that the collecting agent makes a wood tool where the game
    allows it (a table next to it, wood in hand; `deltasim.data.tool_crafts.ToolCrafts`), so the world model sees
    tools made; 0: never."""
    vectorization: Literal["sync", "async"] = "async"
    """`async`: one worker process per real env; `sync`: all envs in the training process."""
    env_length: int | None = None
    """Episode length limit of the real train and test envs (None: the env's default, 10 000 for Crafter)."""
    flush_every: int = 16_000
    """Real steps between writes of the running (incomplete) episodes, so a killed run loses at most these."""
    tokenizer_start_epoch: int = 1
    """First epoch that trains the tokenizer."""
    world_model_start_epoch: int = 1
    """First epoch that trains the world model."""
    agent_start_epoch: int = 1
    """First epoch that trains the agent in the dream."""
    eval_every: int = 50
    """Epochs between evaluations in the real test envs (the last epoch is always evaluated)."""
    keep_every: int = 0
    """Also keep the checkpoint of every this many epochs (and of the last) as `epoch_NNNN.safetensors` beside
    `latest.safetensors`, so that a run's epochs can be scored afterwards and one chosen (0: the latest only)."""
    num_test_envs: int = 32
    """Real test envs stepped together during an evaluation."""
    eval_episodes: int = 64
    """Test episodes per evaluation."""
    eval_temperature: float = 1.0
    """Sampling temperature of the policy in evaluation (epsilon is 0)."""
    sb3_num_envs: int = 16
    """Dream envs an SB3 agent (`--agent sb3:NAME`) learns in."""
    sb3_steps_per_epoch: int | None = None
    """Imagined steps per epoch for an SB3 agent (None: the native agent's updates x batch x horizon)."""
    sb3_n_steps: int = 64
    """`n_steps` of on-policy SB3 algorithms (PPO, A2C): steps per env between updates."""
    sb3_batch_size: int = 256
    """`batch_size` of SB3 algorithms that take one."""
    sb3_buffer_size: int = 50_000
    """Replay-buffer size of off-policy SB3 algorithms (DQN): 64x64x3 frames take 12 kB each, twice."""
    sb3_dream_horizon: int = 100
    """Dream episodes of an SB3 agent are truncated after this many steps."""
    sb3_entropy_coef: float | None = None
    """`ent_coef` of SB3 algorithms that take one (PPO, A2C): the policy's entropy bonus (None: the algorithm's
    default, 0.0 for PPO)."""
    sb3_unlocked_input: bool = False
    """Beyond the paper: an SB3 agent also observes the achievements its episode has unlocked so far
    (`{"image", "unlocked"}` observations, `MultiInputPolicy`; needs a world model with achievement memory)."""

