"""``python -m drake_control.cli``: the ``drake-control`` command."""

import sys

from drake_control.cli.commands import main

sys.exit(main())
