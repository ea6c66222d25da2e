"""``python -m taskctl.cli``: the ``taskctl`` command."""

import sys

from taskctl.cli import main

sys.exit(main())
