"""``python -m gripforce.cli``: the command line."""

import sys

from gripforce.cli import main

sys.exit(main())
