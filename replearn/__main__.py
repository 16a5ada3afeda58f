"""``python -m replearn``: the ``replearn`` command."""

import sys

from replearn.cli import main

sys.exit(main())
