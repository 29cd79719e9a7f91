import sys

from affnas.cli import main

sys.exit(main())
