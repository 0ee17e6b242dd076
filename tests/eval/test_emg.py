"""The muscle figure's EMG timing says whose it is: other published gait EMG, not the paper's."""

from __future__ import annotations

import numpy as np

from uniexo.eval import emg, figures
from uniexo.eval.report import FIGURES


def test_the_note_names_every_source_drawn_and_the_papers_own():
    note = emg.source_note()
    assert note.startswith("EMG peak timing from Ericson 1986 and Winter 1991, not the paper's EMG")
    assert "Schreiber & Moissenet 2019" in note and "Camargo et al. 2021" in note
    assert all(p["cite"] in note and p["source"].startswith(p["cite"].split()[0]) for p in emg.EMG_PEAKS.values())


def test_the_figure_and_its_caption_carry_the_note(tmp_path, monkeypatch):
    assert emg.source_note() in FIGURES["muscle_activation.png"]
    drawn = {}

    def keep(fig, path, dpi=100):
        drawn["title"] = fig._suptitle.get_text()
        drawn["labels"] = {t.get_text() for ax in fig.axes for t in ax.texts}
        figures.pyplot().close(fig)
        return path

    monkeypatch.setattr(figures, "save", keep)
    profiles = {"GMax": np.ones(101), "Ilio": None, "TA": np.linspace(0, 1, 101)}
    figures.plot_muscles(profiles, emg.EMG_PEAKS, 0.6, tmp_path / "m.png", 3, note=emg.source_note())
    assert emg.source_note() in drawn["title"]
    assert {"Ericson 1986", "Winter 1991"} <= drawn["labels"]  # each marked peak says whose it is
