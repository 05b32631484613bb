import sys

from mjleg.cli import main

sys.exit(main())
