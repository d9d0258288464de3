import sys

from clapview.cli import main

sys.exit(main())
