import sys

from clapview.cli.main import main

sys.exit(main())
