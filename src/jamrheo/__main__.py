import sys

from jamrheo.cli import main

sys.exit(main())
