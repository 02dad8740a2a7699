"""``python -m fsmc_pin.cli``: the same as the ``fsmc-pin`` console script."""

import sys

from . import main

sys.exit(main())
