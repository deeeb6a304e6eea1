"""Entry point: ``python -m ros2lite ...`` behaves as ``ros2 ...``."""

import sys

from ros2lite.cli import main

sys.exit(main())
