"""`python -m exo_rmrctc.cli`: the same as `exo-rmrctc`."""
import sys

from exo_rmrctc.cli import main

sys.exit(main())
