"""``python -m fetchd`` is the ``fetchd`` command."""

import sys

from .cli.fetchd_main import main

sys.exit(main())
