"""``python -m train train|evaluate ...`` (the same commands as ``reflex train|evaluate``)."""

import sys

from reflex_gym.apps.train_commands import main

sys.exit(main())
