"""``python -m qzsfric``: the same command line as the ``qzsfric`` script (useful where the
script is not on PATH, e.g. from a notebook's kernel environment)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
