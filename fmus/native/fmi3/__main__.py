"""``python -m fmus.native.fmi3``: build the FMI 3.0 versions of the native FMUs."""

import sys

from fmus.native.fmi3 import main

sys.exit(main())
