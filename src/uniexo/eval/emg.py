"""EMG peak timing over the walking cycle, marked on the muscle figure (paper Fig. "gait cycle" (b)).

Not the paper's EMG. The paper overlays surface EMG from Schreiber & Moissenet 2019 (gluteus maximus)
and Camargo et al. 2021 (the other muscles), and its text gives only how far the simulated peaks sit
from that EMG (within 5 %, 8-11 % later, rectus femoris in swing against loading), never where the EMG
peaks, so its values cannot be read from the paper. The peak phases here come from other published
gait EMG (each entry's `source`); the figure and its caption name them and say they are not the paper's.
"""

from __future__ import annotations

PAPER_EMG = "Schreiber & Moissenet 2019 for GMax, Camargo et al. 2021 for the others"

# % of the walking cycle from heel strike; `cite` labels the figure. Iliopsoas is deep: no surface EMG (the paper
# says so too).
EMG_PEAKS: dict[str, dict] = {
    "GMax": {
        "peak_pct": 0.0,
        "cite": "Ericson 1986",
        "source": "Ericson, Nisell & Ekholm 1986, J Rehabil Med 18:159 (peak at heel strike)",
    },
    "RF": {"peak_pct": 0.0, "cite": "Ericson 1986", "source": "Ericson, Nisell & Ekholm 1986 (peak at heel strike)"},
    "VL": {"peak_pct": 0.0, "cite": "Ericson 1986", "source": "Ericson, Nisell & Ekholm 1986 (peak at heel strike)"},
    "BFlh": {"peak_pct": 0.0, "cite": "Ericson 1986", "source": "Ericson, Nisell & Ekholm 1986 (peak at heel strike)"},
    "MGas": {
        "peak_pct": 45.0,
        "cite": "Ericson 1986",
        "source": "Ericson, Nisell & Ekholm 1986 (peak at push-off, placed at 45 %)",
    },
    "Sol": {
        "peak_pct": 45.0,
        "cite": "Ericson 1986",
        "source": "Ericson, Nisell & Ekholm 1986 (peak at push-off, placed at 45 %)",
    },
    "TA": {
        "peak_pct": 2.0,
        "cite": "Winter 1991",
        "source": "Winter 1991, Biomechanics and Motor Control of Human Gait (loading response)",
    },
}


def source_note(peaks: dict[str, dict] = EMG_PEAKS) -> str:
    """One line for the figure and its caption: whose EMG peak timing is drawn, and that it is not the paper's."""
    cites = list(dict.fromkeys(p["cite"] for p in peaks.values()))
    return f"EMG peak timing from {' and '.join(cites)}, not the paper's EMG ({PAPER_EMG})"
