"""`python -m geobdi` is the `geobdi` command."""

import sys

from geobdi.cli import main

sys.exit(main())
