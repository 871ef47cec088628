"""The full Dyna loop (collect -> world model -> agent in the dream -> evaluate). Not implemented yet (issue 5)."""

import sys

if __name__ == "__main__":
    sys.exit("train_agent.py: not yet — the Dyna loop lands with issue 5")
