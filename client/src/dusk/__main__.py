"""``python -m dusk``: the same as the ``dusk`` command."""

import sys

from .cli import main

sys.exit(main())
