"""hic's exceptions: kept importable here for existing code; they live in :mod:`hic_common.errors`."""

from hic_common.errors import *  # noqa: F401,F403
from hic_common.errors import __all__  # noqa: F401
