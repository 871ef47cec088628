"""A checkpoint's world model given a zero pay input (`WorldModelConfig.frames_given_pay` with both maps at zero):
the same Δ-token predictions as the file's, but the dream draws each step's rest reward by sign instead of paying
the reward head's mean, as a `frames_given_pay` model's dream does. The readout control for a pay-trained model.

    .venv/bin/python benchmarks/session37/zero_pay.py IN OUT
"""

from __future__ import annotations

import argparse
import copy

from deltasim.checkpoint import load_checkpoint, save_tensors
from deltasim.models.world_model import WorldModel
from deltasim.training.warm_start import load_world_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt")
    parser.add_argument("out")
    args = parser.parse_args()
    ckpt = load_checkpoint(args.ckpt)
    if ckpt.config.world_model.frames_given_pay:
        raise SystemExit(f"{args.ckpt}: already draws frames given the pay")
    config = copy.deepcopy(ckpt.config)
    config.world_model.frames_given_pay = True
    net = WorldModel(config.world_model)
    load_world_model(ckpt, net)  # the file's weights and zero pay maps
    tensors = {**ckpt.tensors, **{f"world_model.{k}": v for k, v in net.state_dict().items() if k.startswith("pay.")}}
    provenance = {**ckpt.provenance, "zero_pay_from": str(args.ckpt)}
    save_tensors(args.out, config, tensors, provenance)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
