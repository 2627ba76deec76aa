"""The report's events panel stays readable however many events a run writes: one lane per
kind of event, one text per lane (a run to failure writes a prediction every 30 s; one label
per event ran into the next)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hil.records.report import EVENT_TEXT, _events_panel


def test_hundreds_of_events_make_one_lane_and_one_label_per_kind() -> None:
    events = ([{"t": 5.0, "kind": "diagnosis.model1.detection", "text": "fault detected"}]
              + [{"t": 30.0 + 30 * k, "kind": "prognosis.prediction",
                  "text": f"EOL {10 + k:.2f} min (90 %: a–b), RUL {k:.2f} min " * 3}
                 for k in range(300)]
              + [{"t": 9030.0, "kind": "safety.failure", "text": "the motor failed"}])
    fig, ax = plt.subplots()
    try:
        _events_panel(ax, events, 9030.0)
        labels = [t.get_text() for t in ax.get_yticklabels()]
        assert labels == ["diagnosis.model1.detection", "prognosis.prediction", "safety.failure"]
        texts = [t.get_text().strip() for t in ax.texts]
        assert len(texts) == 3  # the last event of each kind, not 302 labels
        assert all(len(t) <= EVENT_TEXT for t in texts)
        assert texts[1].endswith("…")  # a long text is cut, the summary file has it all
    finally:
        plt.close(fig)
