"""``python -m bench.recorder``: see the package docstring."""

import sys

from .cli import main

sys.exit(main())
