"""``python -m reflex_gym.apps``: the same as the ``reflex`` command."""

import sys

from reflex_gym.apps.cli import main

sys.exit(main())
