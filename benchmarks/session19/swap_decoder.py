"""Session 19: a checkpoint = DECODER_CKPT's tokenizer (whose encoder was frozen, so its tokens are BASE_CKPT's)
+ BASE_CKPT's world model, start bank and actor-critic. Refuses tokenizers whose encoder side differs
(`deltasim.checkpoint_combine.combine_checkpoints` since session 22).

    .venv/bin/python benchmarks/session19/swap_decoder.py DECODER_CKPT BASE_CKPT OUT
"""
import sys

from deltasim.checkpoint_combine import combine_checkpoints

decoder_path, base_path, out = sys.argv[1:4]
print("wrote", combine_checkpoints(out, base_path, tokenizer=decoder_path))
