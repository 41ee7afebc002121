"""Robot models: kept importable here for existing code; they live in :mod:`hic_common.model`."""

from hic_common.model import *  # noqa: F401,F403
from hic_common.model import __all__  # noqa: F401
