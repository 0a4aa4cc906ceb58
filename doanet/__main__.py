"""``python -m doanet`` is the ``doanet`` command."""

import sys

from doanet.services.cli import main

sys.exit(main())
