"""`python -m pushplan.cli`: the `pushplan` command."""

import sys

from pushplan.cli import main

if __name__ == "__main__":
    sys.exit(main())
