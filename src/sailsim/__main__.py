"""``python -m sailsim``: the same as the ``sailsim`` command."""

import sys

from .cli import main

sys.exit(main())
