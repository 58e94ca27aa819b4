"""``python -m gripforce``: the command line."""

import sys

from gripforce.cli import main

if __name__ == "__main__":  # importing this module (autodoc, pkgutil walks) must not run the CLI
    sys.exit(main())
