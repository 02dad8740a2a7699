"""``python -m fsmc_pin.studies.tuning``: rerun the tuning studies (docs/tuning.md)."""

from .study import main

raise SystemExit(main())
