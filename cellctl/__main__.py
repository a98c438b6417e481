"""``python -m cellctl`` and the ``cellctl`` console script."""

from __future__ import annotations

import sys

from cellctl.cli import main

if __name__ == "__main__":
    sys.exit(main())
