"""`python -m warp_nutbolt` is the `warp-nutbolt` command."""

import sys

from warp_nutbolt.cli.main import main

sys.exit(main())
