"""Every text of a saved figure has the size the shipped style sheet says (titles, legends, ticks)."""

import matplotlib
import numpy as np
import pandas as pd

from figures import elbow as figs
from figures.style import STYLE, STYLE_FILE, save_figure


def _sizes(fig) -> dict[str, set[float]]:
    out = {"title": set(), "suptitle": set(), "legend": set(), "tick": set(), "label": set()}
    for ax in fig.axes:
        out["title"].add(ax.title.get_fontsize())
        out["label"] |= {ax.xaxis.label.get_fontsize(), ax.yaxis.label.get_fontsize()}
        out["tick"] |= {t.get_fontsize() for t in ax.get_xticklabels() + ax.get_yticklabels()}
        if ax.get_legend() is not None:
            out["legend"] |= {t.get_fontsize() for t in ax.get_legend().get_texts()}
    if fig._suptitle is not None:
        out["suptitle"].add(fig._suptitle.get_fontsize())
    return out


def test_style_file_is_the_style_in_force():
    want = matplotlib.rc_params_from_file(str(STYLE_FILE), use_default_template=False)
    assert float(want["font.size"]) == 8.0 and float(want["legend.fontsize"]) == 7.0
    for key in ("axes.titlesize", "legend.fontsize", "xtick.labelsize", "font.size"):
        assert matplotlib.rcParams[key] == STYLE[key], key


def test_saved_figure_text_sizes_match_the_style(tmp_path):
    fig9 = pd.DataFrame({"commanded_n_m_per_rad": [5.0, 10.0], "fitted_n_m_per_rad": [5.1, 10.2],
                         "relative_error_pct": [2.0, 2.0], "intercept_n_m": [0.0, 0.0], "r_squared": [0.99, 0.99]})
    traces = {5.0: pd.DataFrame({"displacement_rad": np.linspace(-0.1, 0.1, 20), "torque_n_m": np.linspace(0.5, -0.5, 20)}),
              10.0: pd.DataFrame({"displacement_rad": np.linspace(-0.1, 0.1, 20), "torque_n_m": np.linspace(1, -1, 20)})}
    fig = figs.fig9(traces, fig9)
    sizes = _sizes(fig)
    save_figure(fig, tmp_path / "fig9")
    assert sizes["title"] <= {8.0} and sizes["label"] <= {8.0} and sizes["tick"] == {7.0}
    assert sizes["legend"] <= {6.0, 7.0}  # 7 pt from the style; a few legends ask for 6 pt explicitly
    assert (tmp_path / "fig9.pdf").stat().st_size > 0 and (tmp_path / "fig9.png").stat().st_size > 0


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _pdf_media_box_pt(path) -> list[float]:
    import re

    return [float(v) for v in re.search(rb"/MediaBox \[([^]]*)\]", path.read_bytes()).group(1).split()]


def test_saved_files_hold_a_label_reaching_past_the_figure(tmp_path):
    """Laid out once, each file cropped to its own ink: an x label wider than the figure is in both
    files whole (constrained layout leaves a label's width out), and each file's box is what a
    ``savefig(bbox_inches="tight")`` of its own format would crop the same layout to."""
    import io
    import re

    import matplotlib.pyplot as plt

    from figures.style import _lay_out_once, new_figure

    def figure():
        fig, axes = new_figure(3.0, 2.0, ncols=2)
        for ax in axes:
            ax.plot([0, 1], [0, 1])
            ax.set_ylabel("torque (N m)")
        axes[1].set_xlabel("repetition time (%): flexion | extension of the elbow")
        return fig

    save_figure(figure(), tmp_path / "wide")
    width_px, height_px = _png_size(tmp_path / "wide.png")
    assert width_px > 3.0 * 300  # the label reaches past the 3 in figure and is kept
    x0, y0, x1, y1 = _pdf_media_box_pt(tmp_path / "wide.pdf")
    assert x1 - x0 > 3.0 * 72
    # the same layout cropped by savefig itself, one format at a time
    with plt.rc_context(STYLE):
        for suffix in ("png", "pdf"):
            fig = figure()
            _lay_out_once(fig)
            buf = io.BytesIO()
            fig.savefig(buf, format=suffix, bbox_inches="tight")
            plt.close(fig)
            data = buf.getvalue()
            if suffix == "png":
                assert (int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")) == (width_px, height_px)
            else:
                box = [float(v) for v in re.search(rb"/MediaBox \[([^]]*)\]", data).group(1).split()]
                assert box == [x0, y0, x1, y1]


def test_saved_figure_is_laid_out_once_and_same_bytes_twice(tmp_path):
    """The layout engine is off once the figure is laid out (neither savefig lays it out again), and the
    same figure saved twice gives the same PDF and PNG bytes."""
    from figures.style import _lay_out_once

    def figure():
        fig = figs.table2_figure(pd.DataFrame([{"modality": m, "parameter": p, "value": float(i)}
                                               for i, m in enumerate(figs.MODALITIES) for p in ("W", "Ks", "Kd")]))
        return fig

    fig = figure()
    _lay_out_once(fig)
    assert fig.get_layout_engine() is None
    for stem in ("a", "b"):
        save_figure(figure(), tmp_path / stem)
    for suffix in (".pdf", ".png"):
        assert (tmp_path / f"a{suffix}").read_bytes() == (tmp_path / f"b{suffix}").read_bytes()
