"""``python -m mtn_fmu.cli``: the ``mtn-fmu`` command."""

import sys

from mtn_fmu.cli import main

sys.exit(main())
