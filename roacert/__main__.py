import sys

from roacert.cli import main

sys.exit(main())
