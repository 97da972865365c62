"""``python -m agents.cli``: the ``terresoro`` command with this interpreter."""

import sys

from agents.cli import main

sys.exit(main())
