import sys

from hyperjax.cli import main

sys.exit(main())
