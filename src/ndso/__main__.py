"""``python -m ndso``: the same as the ``ndso`` command."""

import sys

from .cli import main

sys.exit(main())
