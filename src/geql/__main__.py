"""``python -m geql``: the ``geql`` command line."""

import sys

from geql.cli import main

sys.exit(main())
