"""``python -m train train|evaluate ...`` (the same commands as ``reflex train|evaluate``)."""

import sys

from .cli import main

sys.exit(main())
