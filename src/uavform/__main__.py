"""``python -m uavform``: the command line."""

import sys

from uavform.cli.main import main

sys.exit(main())
