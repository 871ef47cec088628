#!/usr/bin/env bash
# Session 23: epoch files of session23/dyna_continue.sh scored as every agent since session 4: 96 real episodes per
# world set, eval seed 1234 (the agent figures' worlds) and 999 (the selection seed), one after the other (agent_eval.py
# runs on one thread) (the shipped file's own figures on the same worlds: session 22, 3.87% and 3.58%). Session 29's
# script does the work; this run's files are named epoch_E.safetensors, E as given (no zero padding).
#   benchmarks/session23/evaluate.sh RUN EPOCH [EPOCH ...]      # skips files already scored
set -euo pipefail
cd "$(dirname "$0")/../.."
SESSION=session23 EPOCH_FMT=%s exec benchmarks/session29/evaluate.sh "$@"
