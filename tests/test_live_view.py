"""The live view: the page in a real headless browser (Debian's chromium and its driver)
while a run goes on, its stop button through the bridge's safe stop, and ``hil view`` of a
recording with its time slider. Screenshots go to ``test-artifacts/`` (or
``$HIL_TEST_ARTIFACTS``)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from drivers.streams import SampleBlock
from hil.scenario.config import SafetyLimits
from hil.view.model import ViewConfig, ViewModel

ROOT = Path(__file__).parents[1]
DEMO = ROOT / "hil" / "data" / "scenarios" / "demo.toml"
ARTIFACTS = Path(os.environ.get("HIL_TEST_ARTIFACTS", ROOT / "test-artifacts"))
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
browser = pytest.mark.skipif(not (CHROMIUM and DRIVER),
                             reason="needs Debian's chromium and chromium-driver "
                                    "(.ci/run installs them)")
ROWS = ("const d = Bokeh.documents[0]; if (!d) return -1; "
        "const m = d.get_model_by_name('rows'); return m ? m.data.t.length : -1;")
#: the stop button is in its widget's shadow DOM: found there and clicked as a user would
CLICK_STOP = ("function find(root) { for (const el of root.querySelectorAll('*')) {"
              " if (el.matches('button.bk-btn-danger')) return el;"
              " if (el.shadowRoot) { const b = find(el.shadowRoot); if (b) return b; } }"
              " return null; }"
              " const b = find(document); if (!b) return false; b.click(); return true;")
TEXT = ("const d = Bokeh.documents[0]; if (!d) return ''; "
        "const m = d.get_model_by_name(arguments[0]); return m ? m.text : '';")


def _stand():
    from hil.scenario.config import default_stand

    return default_stand()


def test_the_view_model_makes_rows_states_and_predictions() -> None:
    """Rows at 10 Hz of stand time from the blocks' last samples, in engineering units; a
    20 kHz stretch that is not there is a gap; the diagnoser's and supervisor's state from
    the events; predictions from the prognosis stream."""
    stand = _stand()
    config = ViewConfig.of(stand, "faulty", SafetyLimits(), title="t")
    model = ViewModel(config)
    per_m = config.counts_per_metre
    axis = stand.axes.faulty
    for k in range(30):  # 3 s of 0.1 s blocks
        t = k * 0.1
        channels = ("sample", "inputs", "outputs", f"{axis}.motor_position",
                    f"{axis}.analog_in")
        record = np.array([[k, 0, 0, 0.01 * per_m, 2.0]])
        model.add(SampleBlock("galil.dr", t, None, channels, ("samples", "bits", "bits",
                                                              "counts", "V"), record,
                              np.array([t])))
        if k < 10:  # the 20 kHz card for the first second only
            model.add(SampleBlock("daq_high", t, 20000.0, ("accel_faulty",), ("V",),
                                  np.full((2000, 1), 0.5)))
        model.add(SampleBlock("daq_low", t, 1000.0, ("load_cell", "tc_housing_faulty"),
                              ("V", "degC"), np.tile([[0.02 * 100.0, 41.0]], (100, 1))))
    rows = model.rows
    assert [round(r["t"], 1) for r in rows[:3]] == [0.0, 0.1, 0.2]
    assert abs(rows[5]["position_faulty"] - 10.0) < 1e-9  # mm
    assert rows[5]["current_faulty"] == 2.0 * config.amps_per_volt
    assert abs(rows[5]["load"] - 100.0) < 1e-9 and rows[5]["tc_housing_faulty"] == 41.0
    assert rows[5]["vibration_faulty"] == pytest.approx(0.5)
    assert np.isnan(rows[-1]["vibration_faulty"])  # no 20 kHz data there: a gap
    model.event(1.0, "diagnosis.model1.detection", "fault detected: current_friction +")
    model.event(2.0, "diagnosis.model1.ambiguity", "candidates: jam, spall")
    model.event(2.5, "safety.current", "combined current 6.4 A beyond 6 A")
    state = model.state()
    assert state["detected_at"] == 1.0 and state["candidates"] == ["jam", "spall"]
    assert state["supervisor"] == "tripped" and "6.4 A" in state["reason"]
    assert ViewModel.state_at(model.events, 1.5)["candidates"] == ["every fault of the table"]
    model.add(SampleBlock("prognosis", 2.0, None, ("t_p", "eol_mean", "eol_lower",
                                                    "eol_upper", "rul_mean",
                                                    "crossing_fraction"),
                          ("s",) * 5 + ("",), np.array([[2.0, 600.0, 500.0, 700.0, 598.0, 1.0]]),
                          np.array([2.0])))
    assert model.predictions == [{"t_p": 2.0, "eol_mean": 600.0, "eol_lower": 500.0,
                                  "eol_upper": 700.0, "rul_mean": 598.0}]


def _scenario(folder: Path, name: str, duration: float) -> Path:
    """The demo, ``duration`` s long. Its controller watchdog waits 2 s and its position-error
    limit is wide, as the project's other real-time tests have them: these tests are about
    the view, and a loaded 2-core CI machine stalling the loop past the stand's 100 ms (or
    holding its setpoints back past the 8 mm ER) is other tests' subject."""
    text = DEMO.read_text().replace("duration = 1200.0", f"duration = {duration}").replace(
        'name = "demo"', f'name = "{name}"').replace(
        "data_record_samples = 16",
        "data_record_samples = 16\nwatchdog_ms = 2000.0\nerror_limit = 200000")
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def _url(proc: subprocess.Popen, timeout: float = 120.0) -> str:
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        m = re.search(r"(http://[0-9.]+:\d+/)", line)
        if m:
            return m.group(1)
    proc.kill()
    raise AssertionError("no view URL: " + "".join(seen))


def _driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1700",
                "--disable-dev-shm-usage"):
        options.add_argument(arg)
    return webdriver.Chrome(service=Service(DRIVER), options=options)


def _until(check, timeout: float, step: float = 0.5):
    deadline = time.monotonic() + timeout
    value = check()
    while not value and time.monotonic() < deadline:
        time.sleep(step)
        value = check()
    return value


#: s a page may take to show what the run did: the view's process yields the CPU to the stand
#: (niceness 10), so on a two-core machine that other tests keep busy it waits its turn
PAGE_WAIT = 90.0


@browser
@pytest.mark.timeout(600)
def test_the_live_view_shows_the_run_and_its_stop_button_stops_it_safely(tmp_path) -> None:
    pytest.importorskip("selenium")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    # long enough that the stop button, not the profile's end, ends it on a loaded machine
    scenario = _scenario(tmp_path, "view", 400.0)
    run = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(scenario), "--speed",
                            "1", "--view", "--out", str(tmp_path)], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    driver = None
    try:
        url = _url(run)
        assert url.startswith("http://127.0.0.1:")  # this machine only, by default
        driver = _driver()
        driver.get(url)
        first = _until(lambda: max(driver.execute_script(ROWS), 0), PAGE_WAIT)
        assert first > 0
        grown = _until(lambda: driver.execute_script(ROWS) > first + 20, PAGE_WAIT)
        assert grown, ("the plots did not update while the run went on" if run.poll() is None
                       else f"the run ended first: {run.communicate(timeout=30)[0]}")
        driver.refresh()  # a reload gets the whole history back, and costs the run nothing
        assert _until(lambda: driver.execute_script(ROWS) > first + 20, PAGE_WAIT)
        diagnosed = _until(lambda: "id='candidates'>jam<" in driver.execute_script(
            TEXT, "diagnosis"), PAGE_WAIT)
        driver.save_screenshot(str(ARTIFACTS / "live-view-diagnosed.png"))
        assert diagnosed, driver.execute_script(TEXT, "diagnosis")
        assert driver.execute_script(CLICK_STOP), "no stop button on the page"
        out, _ = run.communicate(timeout=120)
        assert run.returncode == 3, out  # the operator's stop, through the safe stop
        assert "stopped by the live view's stop button" in out
    finally:
        if driver is not None:
            driver.quit()
        if run.poll() is None:
            run.kill()
            run.wait(timeout=30)
    from hil.records.recording import read_events

    kinds = [k for _, k, _ in read_events(tmp_path / "hil-view.tdms")]
    assert "safety.operator" in kinds and "run.end" in kinds


def _recording(folder: Path) -> Path:
    scenario = _scenario(folder, "recorded", 30.0)
    done = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario), "--out",
                           str(folder)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return folder / "hil-recorded.tdms"


@pytest.mark.timeout(300)
def test_hil_view_serves_a_recording_and_refuses_what_is_not_one(tmp_path) -> None:
    """``hil view`` in a subprocess: the page over HTTP with BokehJS from the package itself
    (no CDN), and exit 2 with a clear error for a file that is not there."""
    missing = subprocess.run([sys.executable, "-m", "hil.cli", "view",
                              str(tmp_path / "none.tdms")], capture_output=True, text=True,
                             timeout=60)
    assert missing.returncode == 2 and "no such recording" in missing.stderr
    tdms = _recording(tmp_path)
    view = subprocess.Popen([sys.executable, "-m", "hil.cli", "view", str(tdms)],
                            stdout=subprocess.PIPE, text=True)
    try:
        url = _url(view)
        page = urllib.request.urlopen(url, timeout=30).read().decode()
        assert "FLEA live view" in page
        scripts = re.findall(r'<script[^>]+src="([^"]+)"', page)
        assert scripts and all(s.startswith("/static/") for s in scripts)  # from the package
        js = urllib.request.urlopen(url.rstrip("/") + scripts[0], timeout=30).read()
        assert len(js) > 100_000
    finally:
        view.terminate()
        view.wait(timeout=30)
    if CHROMIUM and DRIVER:
        _slider(tdms)


def _slider(tdms: Path) -> None:
    """In the browser: the recording's time slider moves what the panels show."""
    pytest.importorskip("selenium")
    view = subprocess.Popen([sys.executable, "-m", "hil.cli", "view", str(tdms)],
                            stdout=subprocess.PIPE, text=True)
    driver = None
    try:
        url = _url(view)
        driver = _driver()
        driver.get(url)
        total = _until(lambda: max(driver.execute_script(ROWS), 0), 30.0)
        assert total > 250  # 30 s at 10 Hz
        assert "jam" in driver.execute_script(TEXT, "diagnosis")
        driver.execute_script("const s = Bokeh.documents[0].get_model_by_name('slider');"
                              " s.value = 4.0; s.value_throttled = 4.0;")
        assert _until(lambda: driver.execute_script(ROWS) <= 41, 20.0)
        assert "no fault detected" in driver.execute_script(TEXT, "diagnosis")  # at 4 s
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(ARTIFACTS / "recording-view-at-4s.png"))
    finally:
        if driver is not None:
            driver.quit()
        view.terminate()
        view.wait(timeout=30)


@pytest.mark.timeout(300)
def test_hil_run_serves_its_live_view_while_it_runs(tmp_path) -> None:
    """``hil run … --view`` in a subprocess, no browser: the URL is printed, the page is
    served while the stand runs, and the run ends as it would without the view."""
    scenario = _scenario(tmp_path, "served", 8.0)
    run = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(scenario), "--speed",
                            "1", "--view", "127.0.0.1:0", "--out", str(tmp_path)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url = _url(run)
        page = urllib.request.urlopen(url, timeout=30).read().decode()
        assert "FLEA live view — served" in page
        out, _ = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(timeout=30)
    assert run.returncode == 0, out
    assert (tmp_path / "hil-served.tdms").is_file()
