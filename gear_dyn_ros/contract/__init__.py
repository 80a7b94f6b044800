"""The contract between the node, its recordings and every reader: plain data only.

Topic names, message types and QoS (:mod:`.topics`), the PointCloud2 field layouts
(:mod:`.layouts`), the event kind and channel codes (:mod:`.events`) and the names of the MCAP
metadata records (:mod:`.records`).  This room imports nothing of the package, so the model,
the recorder, the reader, the replay node and the analysis all agree on one definition and any
of them can import it.
"""

from .events import *  # noqa: F401,F403
from .layouts import *  # noqa: F401,F403
from .records import *  # noqa: F401,F403
from .topics import *  # noqa: F401,F403
