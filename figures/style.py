"""Shared figure style: publication-quality vector PDF and PNG, labelled axes with units.

Every figure function builds a matplotlib Figure and hands it to :func:`save_figure`, which writes
``<stem>.pdf`` and ``<stem>.png`` atomically (no half-written figure after an interruption).

Each figure is laid out (constrained layout) once, on the 300 dpi PNG's renderer, and both files are
drawn from that one layout (:func:`_lay_out_once`); each file is cropped to what it draws plus
``savefig.pad_inches``, measured with its own text metrics (:func:`_ink_box`). ``savefig`` alone
would lay the figure out again for each file, and draw it once more to find its box, about a fifth
of the time of saving it (docs/performance.md).

The style is the shipped ``rehab.mplstyle`` (:data:`STYLE_FILE`), applied for the whole figure build
when this module is imported: text sizes are fixed when a text is made, so a style applied only
while the axes are created would leave titles and legends at matplotlib's defaults.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no screen needed: figures are files

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.backends.backend_pdf import PdfFile, RendererPdf  # noqa: E402
from matplotlib.transforms import Bbox  # noqa: E402

from rehab_core.atomic import atomic_output  # noqa: E402

#: Single-column and double-column widths of a typical journal page (inches).
COLUMN_IN = 3.5
PAGE_IN = 7.16

#: The shipped style sheet, and its settings.
STYLE_FILE = Path(__file__).with_name("rehab.mplstyle")
STYLE = dict(matplotlib.rc_params_from_file(str(STYLE_FILE), use_default_template=False))
plt.style.use(str(STYLE_FILE))

#: Colours per therapy modality / condition (colour-blind safe, Okabe-Ito).
PALETTE = ("#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7")


def new_figure(width_in: float = COLUMN_IN, height_in: float = 2.4, **subplots):
    """A figure in the project style; ``subplots`` go to ``plt.subplots``."""
    return plt.subplots(figsize=(width_in, height_in), constrained_layout=True, **subplots)


def _lay_out_once(fig) -> None:
    """Lay ``fig`` out as ``savefig`` would for the 300 dpi PNG, then remove its layout engine.

    The layout engine runs in a draw that renders nothing, on the PNG's renderer (as ``savefig``
    runs it), and is then taken off, so that neither ``savefig`` lays the figure out again.
    """
    fig.set_dpi(STYLE["savefig.dpi"])
    fig.draw_without_rendering()
    with plt.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)  # None here means no engine at all


def _ink_box(fig, suffix: str) -> Bbox:
    """What ``bbox_inches="tight"`` crops the laid-out ``fig`` to in ``suffix``'s format (inches, padded).

    Each format measures its text with its own metrics (the PNG's hinted 300 dpi Agg text, the PDF's
    72 dpi font metrics), as ``savefig`` would, so a label reaching past the figure's edge is inside
    both files' boxes.
    """
    pad = STYLE["savefig.pad_inches"]
    if suffix == ".png":
        return fig.get_tightbbox().padded(pad)
    dpi = fig.dpi
    fig.set_dpi(72)  # a vector file's figure is measured at 72 dpi (as FigureCanvasPdf.print_pdf sets it)
    try:
        width_in, height_in = fig.get_size_inches()
        return fig.get_tightbbox(RendererPdf(PdfFile(io.BytesIO()), 72, height_in, width_in)).padded(pad)
    finally:
        fig.set_dpi(dpi)


def save_figure(fig, stem: str | Path) -> list[Path]:
    """Write ``<stem>.pdf`` (vector) and ``<stem>.png`` (300 dpi) atomically; closes the figure."""
    stem = Path(stem)
    paths = []
    with plt.rc_context(STYLE):  # savefig settings even if a caller changed the global style
        _lay_out_once(fig)
        for suffix in (".pdf", ".png"):
            path = stem.with_suffix(suffix)
            # no creation date in the PDF: the same data give the same bytes
            metadata = {"CreationDate": None} if suffix == ".pdf" else None
            with atomic_output(path) as tmp:
                fig.savefig(tmp, format=suffix[1:], metadata=metadata, bbox_inches=_ink_box(fig, suffix))
            paths.append(path)
    plt.close(fig)
    return paths
