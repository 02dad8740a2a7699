"""``python -m fsmc_pin``: the same as the ``fsmc-pin`` console script."""

import sys

from .cli import main

sys.exit(main())
