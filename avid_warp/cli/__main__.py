"""``python -m avid_warp.cli``: the ``avid-warp`` command."""

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
