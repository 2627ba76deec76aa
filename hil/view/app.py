"""The page: Bokeh figures and panels over a :class:`Store`, one document per browser tab.

Bokeh's server is the library here because its JavaScript (BokehJS) ships inside the Python
package and is served by the same process — nothing is fetched from the internet, which a
lab or an aircraft does not have — and because its documents are kept in step with the
Python side over one websocket: a tab that reloads gets a new document built from the
store's whole history, a tab that goes away costs nothing but its document. Each document
pulls what is new from the store once a second.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

from hil.view.model import PREDICTION_FIELDS, ROW_FIELDS, TEMPERATURES

#: points each time series keeps in a live tab: the last ten minutes at 10 Hz (a recording
#: shows all of it); redrawing more is what a browser on the stand's machine pays for
ROLLOVER = 6000
UPDATE_MS = 1000
#: the α of the α-λ cone (the paper's Fig. 12 uses α = 0.2)
ALPHA = 0.2


class Store:
    """What the view has been told, shared by the documents (one writer, many readers)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.config: dict = {}
        self.rows: list[dict] = []
        self.events: list[tuple[float, str, str]] = []
        self.predictions: list[dict] = []
        self.state: dict = {}
        self.ended = False

    def since(self, rows: int, events: int, predictions: int):
        """What arrived since the given counts, and the state (for a session's next update)."""
        with self.lock:
            return (self.rows[rows:], self.events[events:], self.predictions[predictions:],
                    dict(self.state), self.ended)


def _columns(rows: list[dict], fields: tuple[str, ...]) -> dict[str, list]:
    return {f: [r.get(f, math.nan) for r in rows] for f in fields}


def _event_columns(events: list[tuple[float, str, str]]) -> dict[str, list]:
    return {"t": [round(e[0], 2) for e in events], "kind": [e[1] for e in events],
            "text": [e[2] for e in events]}


def _cone(predictions: list[dict]) -> dict[str, list]:
    """The α-cone about the latest EOL: RUL = EOL − t ± α·(EOL − t).

    Over the predictions' times (the true EOL is not known while the run goes on; the newest
    estimate stands in).
    """
    if not predictions:
        return {"t": [], "rul": [], "lower": [], "upper": []}
    eol = predictions[-1]["eol_mean"]
    t = [p["t_p"] for p in predictions] + [eol]
    rul = [max(eol - x, 0.0) / 60.0 for x in t]
    return {"t": t, "rul": rul, "lower": [r * (1 - ALPHA) for r in rul],
            "upper": [r * (1 + ALPHA) for r in rul]}


def _predictions(predictions: list[dict]) -> dict[str, list]:
    out = _columns(predictions, PREDICTION_FIELDS)
    out["rul_min"] = [r / 60.0 for r in out["rul_mean"]]
    out["rul_lower"] = [max(lo - t, 0.0) / 60.0 for lo, t in zip(out["eol_lower"], out["t_p"],
                                                                  strict=True)]
    out["rul_upper"] = [max(hi - t, 0.0) / 60.0 for hi, t in zip(out["eol_upper"], out["t_p"],
                                                                  strict=True)]
    return out


def _state_html(state: dict, config: dict, ended: bool) -> tuple[str, str]:
    sup = state.get("supervisor", "running")
    colour = {"running": "#2e7d32", "tripped": "#c62828", "ended": "#455a64"}.get(sup, "#455a64")
    reason = state.get("reason", "")
    head = (f"<b>{config.get('title', '')}</b> — stand time {state.get('t', 0.0):.1f} s — "
            f"safety supervisor: <span style='color:{colour}' id='supervisor'><b>{sup}</b>"
            f"</span>" + (f" ({reason})" if reason else ""))
    if state.get("degraded"):
        head += f"<br><span style='color:#ef6c00'>degraded: {state['degraded']}</span>"
    if ended:
        head += " — <b>the run has ended</b>"
    detected = state.get("detected_at")
    cands = ", ".join(state.get("candidates", [])) or "—"
    diag = ("<b>diagnosis</b>: " + ("no fault detected" if detected is None else
                                    f"fault detected at {detected:.2f} s") +
            f"<br>ambiguity set: <span id='candidates'>{cands}</span>"
            f"<br>symbols: {'; '.join(state.get('symbols', [])) or '—'}")
    if state.get("vibration_feature"):
        diag += f"<br>feature: {state['vibration_feature']}"
    if state.get("result"):
        diag += f"<br><b id='result'>{state['result']}</b>"
    return head, diag


def make_document(store: Store, stop: Callable[[], None] | None) -> Callable:
    """A Bokeh application function over ``store``.

    ``stop`` is the stop button's action (None: a recording, which has a time slider instead).
    """

    def build(doc) -> None:
        from bokeh.layouts import column, row
        from bokeh.models import ColumnDataSource, DataTable, Div, Range1d, TableColumn

        rows, events, predictions, state, ended = store.since(0, 0, 0)
        config = store.config
        cursor = [len(rows), len(events), len(predictions)]
        if stop is not None:  # a live tab shows what its time series keep
            rows = rows[-ROLLOVER:]
        sources = {"rows": ColumnDataSource(_columns(rows, ROW_FIELDS), name="rows"),
                   "events": ColumnDataSource(_event_columns(events), name="events"),
                   "predictions": ColumnDataSource(_predictions(predictions),
                                                   name="predictions"),
                   "cone": ColumnDataSource(_cone(predictions), name="cone")}
        x = Range1d(0, max(10.0, rows[-1]["t"] if rows else 10.0))
        stand = _stand_panels(sources["rows"], x, config)
        prog = _prognosis_panel(sources["cone"], sources["predictions"])
        head_html, diag_html = _state_html(state, config, ended)
        head = Div(text=head_html, name="state", sizing_mode="stretch_width")
        diag = Div(text=diag_html, name="diagnosis", width=420)
        table = DataTable(source=sources["events"], name="event_table", height=260, width=520,
                          columns=[TableColumn(field="t", title="t, s", width=60),
                                   TableColumn(field="kind", title="kind", width=160),
                                   TableColumn(field="text", title="text", width=300)])
        control = (_stop_button(stop) if stop is not None else
                   _time_slider(sources, (rows, events, predictions), head, diag, config))
        doc.add_root(column(head, control, row(column(*stand, sizing_mode="stretch_width"),
                                               column(diag, table, prog, width=540),
                                               sizing_mode="stretch_width"),
                            sizing_mode="stretch_width"))
        doc.title = f"FLEA live view — {config.get('title', '')}"
        if stop is None:
            return

        def update() -> None:
            new_rows, new_events, new_preds, now, over = store.since(*cursor)
            cursor[0] += len(new_rows)
            cursor[1] += len(new_events)
            cursor[2] += len(new_preds)
            if new_rows:
                sources["rows"].stream(_columns(new_rows, ROW_FIELDS), rollover=ROLLOVER)
                x.end = max(x.end, new_rows[-1]["t"])
            if new_events:
                sources["events"].stream(_event_columns(new_events))
            if new_preds:
                with store.lock:
                    every = list(store.predictions)
                sources["predictions"].data = _predictions(every)
                sources["cone"].data = _cone(every)
            head.text, diag.text = _state_html(now, config, over)

        doc.add_periodic_callback(update, UPDATE_MS)

    return build


def _stand_panels(src, x, config: dict) -> list:
    """The stand's time series on one shared time axis.

    Positions, currents with the combined limit, load, temperatures with the abort lines, vibration
    energy.
    """
    from bokeh.models import Span
    from bokeh.plotting import figure

    def panel(title: str, y: str, name: str):
        f = figure(height=170, sizing_mode="stretch_width", x_range=x, title=title,
                   y_axis_label=y, tools="pan,wheel_zoom,box_zoom,reset", name=name)
        f.toolbar.logo = None
        return f

    pos = panel("positions and setpoint", "mm", "positions")
    for fld, colour in (("position_faulty", "#1565c0"), ("position_nominal", "#90a4ae")):
        pos.line("t", fld, source=src, color=colour, legend_label=fld.split("_")[1])
    pos.line("t", "position_setpoint", source=src, color="black", line_dash="dashed",
             legend_label="setpoint")
    cur = panel("motor currents and the combined limit", "A", "currents")
    for fld, colour in (("current_faulty", "#1565c0"), ("current_nominal", "#90a4ae"),
                        ("current_load", "#6a1b9a"), ("current_combined", "black")):
        cur.line("t", fld, source=src, color=colour, legend_label=fld.split("_")[1])
    cur.add_layout(Span(location=config.get("current_limit", 6.0), dimension="width",
                        line_color="red", line_dash="dashed"))
    load = panel("load and its setpoint", "N", "load")
    load.line("t", "load", source=src, color="#2e7d32", legend_label="load cell")
    load.line("t", "load_setpoint", source=src, color="black", line_dash="dashed",
              legend_label="setpoint")
    temp = panel("temperatures and the abort lines", "°C", "temperatures")
    for fld, colour in zip(TEMPERATURES, ("#b0bec5", "#78909c", "#ef9a9a", "#c62828"),
                           strict=True):
        temp.line("t", fld, source=src, color=colour, legend_label=fld[3:])
    temp.add_layout(Span(location=config.get("temperature_abort", 60.0), dimension="width",
                         line_color="red", line_dash="dashed"))
    if config.get("failure_temperature"):
        temp.add_layout(Span(location=config["failure_temperature"], dimension="width",
                             line_color="orange", line_dash="dotted"))
    vib = panel("vibration energy (RMS of the 20 kHz accelerometers)", "V", "vibration")
    vib.line("t", "vibration_faulty", source=src, color="#1565c0", legend_label="faulty")
    vib.line("t", "vibration_nominal", source=src, color="#90a4ae", legend_label="nominal")
    panels = [pos, cur, load, temp, vib]
    for f in panels:
        f.legend.location = "top_left"
        f.legend.label_text_font_size = "8pt"
        f.legend.background_fill_alpha = 0.5
    return panels


def _prognosis_panel(cone, pred):
    """RUL with its 90 % band at each prediction, inside the α-λ cone."""
    from bokeh.plotting import figure

    prog = figure(height=220, sizing_mode="stretch_width", title="prognosis: RUL, its 90 %"
                  " band and the α-λ cone (α = 0.2 about the newest EOL)",
                  y_axis_label="RUL, min", x_axis_label="stand time, s", name="prognosis",
                  tools="pan,wheel_zoom,reset")
    prog.toolbar.logo = None
    prog.varea("t", "lower", "upper", source=cone, fill_alpha=0.15, color="grey")
    prog.line("t", "rul", source=cone, color="grey", line_dash="dashed")
    prog.varea("t_p", "rul_lower", "rul_upper", source=pred, fill_alpha=0.3, color="#1565c0")
    prog.scatter("t_p", "rul_min", source=pred, color="#1565c0", size=6)
    return prog


def _stop_button(stop: Callable[[], None]):
    """A live run's stop: the bridge's safe stop, and a button that says it was asked."""
    from bokeh.models import Button

    button = Button(label="Stop the stand (safe stop)", button_type="danger", name="stop")

    def clicked() -> None:
        stop()
        button.label = "Stop requested: the stand is being stopped safely"
        button.disabled = True

    button.on_click(clicked)
    return button


def _time_slider(sources: dict, full: tuple, head, diag, config: dict):
    """A recording's time slider: every panel redrawn as it stood at the chosen time."""
    from bokeh.models import Slider

    rows = full[0]
    end = rows[-1]["t"] if rows else 0.0
    slider = Slider(start=0.0, end=max(end, 0.1), value=max(end, 0.1), step=0.1,
                    title="stand time, s", name="slider", sizing_mode="stretch_width")

    def moved(attr, old, new) -> None:
        r = [x for x in full[0] if x["t"] <= new]
        e = [x for x in full[1] if x[0] <= new]
        p = [x for x in full[2] if x["t_p"] <= new]
        sources["rows"].data = _columns(r, ROW_FIELDS)
        sources["events"].data = _event_columns(e)
        sources["predictions"].data = _predictions(p)
        sources["cone"].data = _cone(p)
        from hil.view.model import ViewModel  # the panels as they stood at that time

        replay = ViewModel.state_at(e, new)
        head.text, diag.text = _state_html(replay, config, False)

    slider.on_change("value_throttled", moved)
    return slider


__all__ = ["Store", "make_document"]
