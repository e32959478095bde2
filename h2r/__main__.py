import sys

from h2r.cli import main

sys.exit(main())
