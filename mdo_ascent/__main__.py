"""``python -m mdo_ascent``: the mdo-ascent command."""
import sys

from .cli import main

sys.exit(main())
