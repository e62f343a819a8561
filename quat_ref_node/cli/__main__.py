"""Allow ``python -m quat_ref_node.cli``."""

import sys

from . import main

sys.exit(main())
