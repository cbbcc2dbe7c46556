"""``python -m flexctrl.cli``: the ``flexctrl`` command."""

import sys

from . import main

sys.exit(main())
