"""``python -m igx_lite``: the command line, :mod:`igx_lite.lab.cli`."""

import sys

from igx_lite.lab.cli import main

if __name__ == "__main__":
    sys.exit(main())
