"""``python -m hexa_kinematics.workspace``."""

import sys

from .cli import main

sys.exit(main())
