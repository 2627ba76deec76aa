"""Reports of a recording: PNG plots and a text summary (``hil report RECORDING.tdms``).

Panels: test-actuator position against its setpoint, motor currents, housing and nut
temperatures with the abort threshold, load force against its setpoint, vibration energy of
both nuts (RMS over 0.1 s windows of the 20 kHz accelerometers), and the events.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on a test stand's control PC or in CI
import matplotlib.pyplot as plt
import numpy as np

from drivers.streams import SampleBlock, Stream, coalesce, concatenate
from hil.records.recording import read_blocks, read_events, read_properties


def _legend(ax, where: str) -> None:
    if ax.get_legend_handles_labels()[0]:  # a panel with no data gets no empty legend
        ax.legend(loc=where, fontsize=8)


def _joined(blocks: dict[str, list[SampleBlock]], name: str) -> SampleBlock | None:
    return concatenate(blocks[name]) if blocks.get(name) else None


def vibration_rms(block: SampleBlock, window: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """RMS per window of every channel: (window centre times, (windows, channels))."""
    n = max(1, round(window * block.rate)) if block.rate else 100
    k = block.n_samples // n
    if k == 0:
        return np.zeros(0), np.zeros((0, block.data.shape[1]))
    data = block.data[: k * n].reshape(k, n, -1)
    times = block.times()[: k * n].reshape(k, n).mean(axis=1)
    return times, np.sqrt(np.nanmean(data ** 2, axis=1))


def summarize(path: str | Path) -> dict:
    """The figures of a recording, for the text summary and ``--json``."""
    blocks = read_blocks(path)
    props = read_properties(path)
    events = read_events(path)
    out: dict = {"recording": str(path), "scenario": props.get("scenario"),
                 "collection_policy": props.get("collection_policy", "full rate"),
                 "streams": {s: sum(b.n_samples for b in bl) for s, bl in blocks.items()},
                 "events": [{"t": t, "kind": k, "text": x} for t, k, x in events]}
    low = _joined(blocks, Stream.DAQ_LOW)
    if low is not None:
        for name in low.channels:
            if name.startswith("tc_"):
                peak = float(np.nanmax(low.column(name)))
                out.setdefault("temperature_max_degC", {})[name] = peak
        out["duration_s"] = float(low.times()[-1] - low.times()[0])
    rec = _joined(blocks, Stream.DATA_RECORD)
    if rec is not None:
        for a in "ABC":
            col = f"{a}.analog_in"
            if col in rec.channels:
                out.setdefault("current_rms_A", {})[a] = float(
                    np.sqrt(np.mean(rec.column(col) ** 2)))
    for key in ("end", "reason", "exit_code"):
        if key in props:
            out[key] = props[key]
    return out


def write_report(path: str | Path, out_dir: str | Path | None = None) -> dict:
    """Write ``<name>.png`` and ``<name>.txt`` beside the recording (or in ``out_dir``)."""
    path = Path(path)
    out_dir = Path(out_dir) if out_dir else path.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    blocks = read_blocks(path)
    if not any(blocks.values()):
        raise ValueError("it holds no stream data (an empty or damaged recording)")
    props = read_properties(path)
    summary = summarize(path)
    config = json.loads(props["config"]) if isinstance(props.get("config"), str) else {}
    fig, axes = plt.subplots(6, 1, figsize=(11, 16), sharex=True)
    rec = _joined(blocks, Stream.DATA_RECORD)
    sp = _joined(blocks, Stream.SETPOINTS)
    low = _joined(blocks, Stream.DAQ_LOW)
    _position_panel(axes[0], rec, sp, float(config.get("counts_per_metre", 2.0e6)))
    _current_panel(axes[1], rec)
    _temperature_panel(axes[2], low, config.get("temperature_abort"))
    _load_panel(axes[3], low, sp, float(config.get("load_cell_volts_per_newton", 0.02)))
    _vibration_panel(axes[4], blocks.get(Stream.DAQ_HIGH))
    _events_panel(axes[5], summary["events"], low.times()[-1] if low is not None else 0.0)
    axes[5].set_xlabel("stand time, s")
    title = f"{path.name} — {summary.get('scenario')}: {summary.get('reason', '')}"
    fig.suptitle(title if len(title) <= TITLE else title[:TITLE - 1] + "…", fontsize=10)
    fig.tight_layout()
    png = out_dir / f"{path.stem}.png"
    fig.savefig(png, dpi=90)
    plt.close(fig)
    txt = out_dir / f"{path.stem}.txt"
    txt.write_text(format_summary(summary))
    summary["png"] = str(png)
    summary["text"] = str(txt)
    return summary


def _position_panel(ax, rec, sp, counts_per_m: float) -> None:
    """The setpoint and both test actuators' positions."""
    if sp is not None:
        ax.plot(sp.times(), sp.column("position_setpoint") * 1e3, "k--", lw=0.8,
                label="setpoint")
    if rec is not None:
        for a, label in (("A", "nominal"), ("B", "faulty")):
            ax.plot(rec.times(), rec.column(f"{a}.motor_position") / counts_per_m * 1e3,
                    lw=0.8, label=f"{label} ({a})")
    ax.set_ylabel("position, mm")
    _legend(ax, "upper right")


def _current_panel(ax, rec) -> None:
    """Every axis's motor current as the controller's analog input reads it."""
    if rec is not None:
        for a in "ABC":
            ax.plot(rec.times(), rec.column(f"{a}.analog_in"), lw=0.6, label=f"axis {a}")
    ax.set_ylabel("motor current, A")
    _legend(ax, "upper right")


def _temperature_panel(ax, low, limit) -> None:
    """The thermocouples, and the abort line the supervisor held the run to."""
    if low is not None:
        for name in low.channels:
            if name.startswith("tc_"):
                ax.plot(low.times(), low.column(name), lw=0.8, label=name[3:])
    if limit:
        ax.axhline(float(limit), color="r", ls=":", label=f"abort {limit} °C")
    ax.set_ylabel("temperature, °C")
    _legend(ax, "upper left")


def _load_panel(ax, low, sp, cell_volts_per_newton: float) -> None:
    """The load cell's force against the load's setpoint."""
    if low is not None:
        ax.plot(low.times(), low.column("load_cell") / cell_volts_per_newton, lw=0.5,
                label="load cell")
    if sp is not None:
        ax.plot(sp.times(), sp.column("force_setpoint"), "k--", lw=0.8, label="setpoint")
    ax.set_ylabel("load force, N")
    _legend(ax, "upper right")


def _vibration_panel(ax, high_blocks) -> None:
    """The accelerometers' windowed RMS, one line per channel.

    Across every stretch the recording holds (a policy recording has snapshots and a triggered
    stretch), NaN between them so no line bridges a gap.
    """
    if high_blocks:
        lines: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        for piece in coalesce(high_blocks, np.inf):
            t, rms = vibration_rms(piece)
            for j, name in enumerate(piece.channels):
                lines.setdefault(name, []).append((t, rms[:, j]))
        for name, parts in lines.items():
            t = np.concatenate([np.append(p[0], np.nan) for p in parts])
            v = np.concatenate([np.append(p[1], np.nan) for p in parts])
            ax.plot(t, v, lw=0.8, label=name)
    ax.set_ylabel("vibration RMS, V")
    _legend(ax, "upper right")


#: Characters of the figure's title (the run's end in full is in the summary file) ...
TITLE = 110
#: ... and of an event's text shown in the plot (the whole text is in the .txt summary).
EVENT_TEXT = 60


def _events_panel(ax, events: list[dict], t_end: float) -> None:
    """One lane per kind of event, a tick at each and the text of the last.

    Lanes in the order the kinds first happened: readable with five events or five hundred (a run's
    prognosis alone writes one every 30 s), where one label per event ran into the next. Every
    event's full text is in the summary file.
    """
    kinds = list(dict.fromkeys(e["kind"] for e in events))
    lane = {k: n for n, k in enumerate(kinds)}
    for kind in kinds:
        mine = [e for e in events if e["kind"] == kind]
        color = "r" if kind.startswith("safety") else "g"
        ax.plot([e["t"] for e in mine], [lane[kind]] * len(mine), "|", color=color, ms=8)
        last = mine[-1]
        text = last["text"] if len(last["text"]) <= EVENT_TEXT else (
            last["text"][:EVENT_TEXT - 1] + "…")
        late = last["t"] > 0.6 * t_end  # written to the left of a late event
        ax.text(last["t"], lane[kind], f"  {text}  ", fontsize=6, va="center",
                ha="right" if late else "left")
    ax.set_yticks(range(len(kinds)))
    ax.set_yticklabels(kinds, fontsize=6)
    ax.set_ylim(-0.7, max(len(kinds), 1) - 0.3)
    ax.set_ylabel("events")


def format_summary(summary: dict) -> str:
    """A run's summary as text."""
    lines = [f"recording  {summary['recording']}",
             f"scenario   {summary.get('scenario')}",
             f"end        {summary.get('end', '?')}: {summary.get('reason', '')}"]
    if "duration_s" in summary:
        lines.append(f"duration   {summary['duration_s']:.1f} s of stand time")
    lines.append("samples    " + ", ".join(f"{k} {v}" for k, v in summary["streams"].items()))
    lines.append(f"collection {summary.get('collection_policy', 'full rate')}")
    for name, value in summary.get("temperature_max_degC", {}).items():
        lines.append(f"max {name:22s} {value:6.1f} °C")
    for axis, value in summary.get("current_rms_A", {}).items():
        lines.append(f"current RMS axis {axis}       {value:6.2f} A")
    for e in summary["events"]:
        lines.append(f"event {e['t']:9.2f} s  {e['kind']}: {e['text']}")
    return "\n".join(lines) + "\n"
