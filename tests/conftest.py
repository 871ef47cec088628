"""Suite-wide test settings."""

import os

import torch

# Small-batch CNN tests run 10x slower with 2 oversubscribed intra-op threads on a busy 2-core machine.
torch.set_num_threads(int(os.environ.get("DELTASIM_TEST_THREADS", "1")))
