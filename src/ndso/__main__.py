"""``python -m ndso``: the same as the ``ndso`` command."""

import sys

from .cli import console_main

sys.exit(console_main())
