import sys

from geql.cli import main

sys.exit(main())
