"""``python -m uavform``: the command line."""

import sys

from uavform.cli import main

sys.exit(main())
