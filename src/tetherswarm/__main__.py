"""``python -m tetherswarm``."""

import sys

from tetherswarm.cli import main

sys.exit(main())
