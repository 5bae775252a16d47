"""Interactive views of runs (``ckik view``): one self-contained HTML page, drawn by plotly.

* :mod:`.source` — what is viewed: one case of a case file or one path of a
  tracking file, run by every selected strategy;
* :mod:`.sampling` — which trace entries become animation frames and curve points;
* :mod:`.limits` — which variables sit at a limit at every entry, and how;
* :mod:`.geometry` — the backbone, gripper axes and limit halos as points, from the model;
* :mod:`.arrays` — numbers as plotly's base64 typed arrays;
* :mod:`.grid` — where scenes and panels sit on the page;
* :mod:`.scenes` — one 3-D scene per strategy;
* :mod:`.panels` — errors over time and the limit strip, with a time cursor;
* :mod:`.animation` — frames, slider, play and pause;
* :mod:`.page` — the figure and its HTML file.
"""

# ruff: noqa: E402 - the imports below come after the check of the extra
from ckik_qp.extras import require

#: What the ``view`` extra enables, for the message of a missing plotly.
FEATURE = "interactive views (ckik view)"

require("plotly", "view", FEATURE)  # before the modules below import it

from experiments.view.page import View, build_view, view_html, write_view
from experiments.view.sampling import DEFAULT_FRAMES, MAX_FRAMES, frame_indices
from experiments.view.source import ViewRun, ViewSource, load_source

__all__ = [
    "DEFAULT_FRAMES",
    "FEATURE",
    "MAX_FRAMES",
    "View",
    "ViewRun",
    "ViewSource",
    "build_view",
    "frame_indices",
    "load_source",
    "view_html",
    "write_view",
]
