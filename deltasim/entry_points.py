"""Console entry points: `deltasim` (the look/collect CLI), `deltasim-train-world-model`, `deltasim-train-agent`.

The repository's `train_world_model.py` and `train_agent.py` call the same functions, so a clone and an
installed wheel behave alike. Errors a user can fix are one line on stderr and a non-zero exit.
"""

from __future__ import annotations

import sys

import deltasim  # noqa: F401  (registers the dream envs)


def _run(prog: str, options_type: type, run, argv: list[str] | None):
    """Parse `options_type` from `argv` and `run` it: (options, result), or None after printing a user error
    (store, checkpoint, bad value, OS) as one line on stderr."""
    import tyro

    from deltasim.checkpoint import CheckpointError
    from deltasim.data.store import StoreError

    try:
        options = tyro.cli(options_type, args=argv)
        return options, run(options)
    except (StoreError, CheckpointError, ValueError, OSError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return None


def train_world_model_main(argv: list[str] | None = None) -> int:
    """`train_world_model.py` / `deltasim-train-world-model`: parse the stage options and run it."""
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    done = _run("train_world_model", WorldModelStageConfig, train_world_model, argv)
    if done is None:
        return 1
    stage, path = done
    run_dir = stage.resolved_run_dir()
    print(f"wrote {path}")
    print(f"run dir {run_dir}: eval.json (held-out metrics per evaluation), reconstructions.png, "
          f"tensorboard/ (tensorboard --logdir {run_dir / 'tensorboard'}), train_state.safetensors (--resume)")
    return 0


def train_agent_main(argv: list[str] | None = None) -> int:
    """`train_agent.py` / `deltasim-train-agent`: parse the run options and run the Dyna loop."""
    from deltasim.training.dyna import TrainAgentConfig, train_agent

    done = _run("train_agent", TrainAgentConfig, train_agent, argv)
    if done is None:
        return 1
    run_dir = done[1]
    print(f"run finished: {run_dir} (summary in {run_dir / 'summary.md'})")
    return 0


def cli_main() -> int:
    """`deltasim` console script: the same as `python -m deltasim`."""
    from deltasim.cli import main

    return main()
