"""`python -m deltasim`: the command-line interface (see deltasim.cli)."""

import sys

from deltasim.cli import main

if __name__ == "__main__":
    sys.exit(main())
