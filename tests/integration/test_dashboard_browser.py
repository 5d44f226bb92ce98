"""The operator console in a real browser: headless Chromium (the system's) over a running 2-robot fleet.

fleet-demo runs for real (world, workstation, two capped robot processes)
with ``--boxes 0 --dashboard 127.0.0.1:0``: the fleet waits for the
operator.  Selenium drives the system's chromium through the system's
chromedriver (Debian's ``chromium`` and ``chromium-driver``, which
``.ci/run`` installs); nothing is downloaded.  Every wait is on a condition
of the page (WebDriverWait), never a sleep.

The screenshots are kept in the tests' tmp_path; the whole page as a 2-robot
fleet delivers its first box is kept at ``$DASHBOARD_SCREENSHOT`` too when that
is set (how the README's picture is taken).
"""

from __future__ import annotations

import contextlib
import http.server
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import Any

import pytest

webdriver = pytest.importorskip("selenium.webdriver", reason="the browser tests need selenium (the test extra)")
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None,
    reason="the browser tests need the system's chromium and chromedriver (Debian: apt-get install chromium "
           "chromium-driver)",
)
WAIT_S = 120.0


_SERVED = ("--serve", "--onboard-fallback", "--idle-exit", "300")
"""A robot that serves the console's jobs, with its own planner when no workstation answers."""


@contextlib.contextmanager
def _robot_console(*args: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """``python -m robot --map forklift ARGS --view plain --dashboard 127.0.0.1:0`` and its page's address
    (the robot's first line on stdout); terminated afterwards unless the test has already ended it."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot", "--map", "forklift", *args, "--view", "plain", "--dashboard", "127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    try:
        line = proc.stdout.readline()
        assert line.startswith("dashboard on http://127.0.0.1:"), line + proc.stderr.read()[-3000:]
        yield proc, line.split()[-1]
    finally:
        if proc.returncode is None:
            proc.terminate()
            proc.communicate(timeout=60)


@pytest.fixture
def fleet_url() -> Iterator[str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", "from robot.fleet.demo import main; raise SystemExit(main())", "--robots", "2",
         "--boxes", "0", "--dashboard", "127.0.0.1:0", "--dashboard-allow-host", "console.lab", "--view", "plain",
         "--realtime", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    line = proc.stdout.readline()          # the runner's own word that the page is up
    try:
        assert line.startswith("dashboard on http://127.0.0.1:"), line + proc.stderr.read()[-3000:]
        yield line.split()[-1]
    finally:
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err[-3000:]
        assert "Traceback" not in err


@pytest.fixture
def browser() -> Iterator[Any]:
    options = webdriver.ChromeOptions()
    assert CHROMIUM is not None and CHROMEDRIVER is not None
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1400,1000"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def _wait(driver: Any, what: str, condition: Any) -> Any:
    return WebDriverWait(driver, WAIT_S, poll_frequency=0.2).until(condition, message=f"waiting for {what}")


def _js(driver: Any, expression: str) -> Any:
    """Read the page in one step: the lists are redrawn every frame, so an element found may be gone next."""
    return driver.execute_script(f"return {expression};")


def _robot_y(driver: Any, rid: str) -> float:
    value = _js(driver, f"document.getElementById('robot-{rid}')?.dataset.y")
    return float(value) if value else -1.0


def _task_state(driver: Any, task: str) -> str | None:
    return _js(driver, f"document.getElementById('task-{task}')?.className")  # type: ignore[no-any-return]


def _result(driver: Any) -> str:
    return str(driver.find_element(By.ID, "op-result").text)


def _operate(driver: Any, robot: str, button: str, tasks: str = "", ident: str = "") -> None:
    Select(driver.find_element(By.ID, "op-robot")).select_by_value(robot)
    for field, text in (("op-tasks", tasks), ("op-id", ident)):
        box = driver.find_element(By.ID, field)
        box.clear()
        if text:
            box.send_keys(text)
    driver.find_element(By.ID, button).click()


#: Armed with a robot's id, its task's and a track ahead of it: the first time the page shows that robot under
#: way (past y 0.2 m, a plan step marked), a MutationObserver notes what the page shows then, and fills in the
#: form's robot and id and presses Cancel, in the same turn of the page's event loop as the update.
_CANCEL_WHEN_UNDER_WAY = """
const [rid, task, ahead] = arguments;
window.cancelSeen = null;
let observer = null;
const look = () => {
  const y = parseFloat(document.getElementById(`robot-${rid}`)?.dataset.y || "-1");
  const current = document.querySelectorAll(`#card-${rid} ol.plan li.current`).length;
  if (window.cancelSeen || !(y > 0.2 && current)) return;
  window.cancelSeen = {y, current, ahead_by: document.getElementById(ahead)?.dataset.by || null,
                       task: document.querySelector(`#card-${rid} dd.task`).textContent};
  observer.disconnect();
  document.getElementById("op-robot").value = rid;
  document.getElementById("op-id").value = task;
  document.getElementById("op-cancel").click();
};
observer = new MutationObserver(look);
observer.observe(document.body, {subtree: true, childList: true, attributes: true, characterData: true});
look();
"""


def test_the_console_shows_the_fleet_live_dispatches_and_cancels(fleet_url: str, browser: Any,
                                                                 tmp_path: Path) -> None:
    browser.get(fleet_url)
    _wait(browser, "the live stream", lambda d: d.find_element(By.ID, "link-state").text == "live")
    # The map: every node by name, the tracks, the shelves and the ramp; both robots.
    names = {e.text for e in browser.find_elements(By.CSS_SELECTOR, "#nodes .node text")}
    assert {"n00", "n03", "n60", "n66"} <= names and len(names) == 28
    assert browser.find_elements(By.CSS_SELECTOR, ".obstacle.shelf") and browser.find_element(By.ID, "obstacle-ramp")
    assert len(browser.find_elements(By.CSS_SELECTOR, "line.track")) == 33
    _wait(browser, "both robots at home", lambda d: all(_robot_y(d, r) == 0.0 for r in ("robot1", "robot2")))
    assert browser.find_element(By.ID, "node-n00").get_attribute("data-by") == "robot1"   # it holds its home

    # Dispatch from the page: robot1 drives north to n03 and home; the page follows it there and back.
    _operate(browser, "robot1", "op-dispatch", tasks="(goto robot1 n03)\n(goto robot1 n00)")
    _wait(browser, "the dispatch's answer", lambda d: "t1 sent to robot1" in _result(d))
    _wait(browser, "robot1 to move north", lambda d: _robot_y(d, "robot1") > 0.3)
    _wait(browser, "t1 done", lambda d: _task_state(d, "t1") == "done")
    # Home: the world's poses reach the page by another stream than the robot's "done", so wait for them.
    _wait(browser, "robot1 home", lambda d: _robot_y(d, "robot1") < 0.05)
    # Its route is given back on the page too: only its home is drawn held, in its colour.
    _wait(browser, "robot1's route released", lambda d: _js(
        d, "[...document.querySelectorAll('#nodes rect[style*=stroke], line.track[style*=stroke]')].length") == 2)
    assert _js(browser, "[...document.querySelectorAll('.reserved')].map(e => e.id).sort()") == ["node-n00", "node-n60"]
    card = browser.find_element(By.ID, "card-robot1")
    assert "1 done" in card.find_element(By.CSS_SELECTOR, "dd.jobs").text

    # A long job for robot2, seen running with its route reserved; then cancelled from the page.
    # Cancelled the moment the page shows robot2 under way (the page's own update, not the test's next poll:
    # a test slowed by a busy machine would otherwise see robot2 reach n66 before it pressed Cancel). Armed
    # before the dispatch, so that however slow the test's next step, the page is watching already.
    browser.execute_script(_CANCEL_WHEN_UNDER_WAY, "robot2", "t2", "track-n65~n66")
    _operate(browser, "robot2", "op-dispatch", tasks="(goto robot2 n66)\n(goto robot2 n60)")
    seen = _wait(browser, "robot2 under way, and Cancel pressed", lambda d: _js(d, "window.cancelSeen"))
    assert seen["y"] > 0.2, seen                                                    # robot2 under way
    assert seen["current"], seen                                                    # its plan on its card
    assert seen["ahead_by"] == "robot2", seen                                       # reserved ahead
    assert "t2" in seen["task"], seen
    _wait(browser, "the CANCEL's answer", lambda d: ":action CANCEL :params (:status done" in _result(d))
    _wait(browser, "t2 cancelled", lambda d: _task_state(d, "t2") == "cancelled")
    _wait(browser, "robot2's card to count it", lambda d: "1 cancelled" in d.find_element(
        By.CSS_SELECTOR, "#card-robot2 dd.jobs").text)
    # It stopped on a node short of n66 and gave its route back: it holds only the node it stands on.
    _wait(browser, "robot2's route released",
          lambda d: not d.find_elements(By.CSS_SELECTOR, "line.track.reserved[data-by='robot2']"))
    _wait(browser, "robot2 holding one node", lambda d: len(
        d.find_elements(By.CSS_SELECTOR, ".node.reserved[data-by='robot2']")) == 1)
    assert _robot_y(browser, "robot2") < 3.0 - 0.1
    held = [e.get_attribute("id") for e in browser.find_elements(By.CSS_SELECTOR, ".node.reserved[data-by='robot2']")]
    assert len(held) == 1, held
    shot = tmp_path / "dashboard.png"
    browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000

    # Beliefs, and a refusal shown on the page rather than a broken one.
    _operate(browser, "robot1", "op-beliefs")
    _wait(browser, "robot1's beliefs", lambda d: "(at robot1 n00)" in _result(d))
    _operate(browser, "robot1", "op-dispatch", tasks="(fly robot1 n03)")
    _wait(browser, "the refusal", lambda d: d.find_element(By.ID, "op-result").get_attribute("data-outcome") == "error"
          and "fly" in _result(d).lower())


def test_with_tokens_the_page_asks_for_the_operators_token(browser: Any, tmp_path: Path) -> None:
    """One robot run with --token-file: the page's token field decides whether its actions are heard."""
    tokens = tmp_path / "robot1.token"           # the robot's own token only (issue 24)
    tokens.write_text("robot1 robot1-secret\n")
    tokens.chmod(0o600)
    operators = tmp_path / "operators"
    operators.write_text("alice alice-secret\n")
    operators.chmod(0o600)
    tokens_args = ("--token-file", str(tokens), "--dashboard-token-file", str(operators))
    with _robot_console(*_SERVED, *tokens_args) as (_proc, url):
        browser.get(url)
        _wait(browser, "the robot on the page", lambda d: _robot_y(d, "robot1") >= 0.0)
        _operate(browser, "robot1", "op-beliefs")
        _wait(browser, "the refusal", lambda d: "expected an operator token" in _result(d))
        browser.find_element(By.ID, "op-token").send_keys("alice-secret")
        _operate(browser, "robot1", "op-beliefs")
        _wait(browser, "robot1's beliefs", lambda d: "(at robot1 node1)" in _result(d))


@pytest.fixture
def other_origin(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """Another origin: a plain web server on another loopback port, serving the files of a directory."""
    site = tmp_path / "site"
    site.mkdir()
    quiet = type("Quiet", (http.server.SimpleHTTPRequestHandler,), {"log_message": lambda *_: None})
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), partial(quiet, directory=str(site)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/", site
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=30)


def _fleet_state(url: str, host: str | None = None) -> dict[str, Any]:
    request = urllib.request.Request(url + "api/state", headers={"Host": host} if host else {})
    with urllib.request.urlopen(request, timeout=60) as reply:
        return json.loads(reply.read())      # type: ignore[no-any-return]


def test_cross_origin_page_a_form_from_another_origin_dispatches_nothing(
        fleet_url: str, browser: Any, other_origin: tuple[str, Path]) -> None:
    """docs/security.md, row dashboard-cross-origin-page: the form a hostile page submits with no token."""
    origin, site = other_origin
    # text/plain turns name=value into '{"robot":...,"x":"="}': valid JSON, sent without CORS's leave.
    (site / "attack.html").write_text(f"""<!doctype html><html><body>
<form id="f" method="POST" action="{fleet_url}api/dispatch" enctype="text/plain">
<input type="hidden" name='{{"robot":"robot1","tasks":"(goto robot1 n03)","x":"' value='"}}'>
</form><script>document.getElementById("f").submit();</script></body></html>""")
    browser.get(origin + "attack.html")
    _wait(browser, "the form's answer", lambda d: d.current_url == fleet_url + "api/dispatch"
          and "forbidden" in d.find_element(By.TAG_NAME, "body").text)
    answer = json.loads(browser.find_element(By.TAG_NAME, "body").text)
    assert "expected a request from this dashboard's own page" in answer["error"]
    assert origin.rstrip("/") in answer["error"]
    assert _fleet_state(fleet_url)["tasks"] == []
    # The control: the page itself dispatches, and its task is the fleet's first, so the form made none.
    browser.get(fleet_url)
    _wait(browser, "the live stream", lambda d: d.find_element(By.ID, "link-state").text == "live")
    _operate(browser, "robot1", "op-dispatch", tasks="(goto robot1 n01)")
    _wait(browser, "the dispatch's answer", lambda d: "t1 sent to robot1" in _result(d))
    assert [t["id"] for t in _fleet_state(fleet_url)["tasks"]] == ["t1"]
    # fleet-demo's --dashboard-allow-host reached the server: that name is served, another is not.
    port = fleet_url.rstrip("/").rpartition(":")[2]
    assert _fleet_state(fleet_url, f"console.lab:{port}")["tasks"]
    with pytest.raises(urllib.error.HTTPError) as refused:
        _fleet_state(fleet_url, f"evil.example:{port}")
    assert refused.value.code == 403


# ------------------------------------------------------------------ layout and access (issue 26)

#: Every pair of map labels whose boxes meet (by more than half a pixel each way), and robot labels over a shelf.
_OVERLAPS = """
const shrink = (r) => ({l: r.left + 0.5, t: r.top + 0.5, r: r.right - 0.5, b: r.bottom - 0.5});
const meet = (a, b) => a.l < b.r && b.l < a.r && a.t < b.b && b.t < a.b;
const texts = [...document.querySelectorAll('#map text')].filter(t => t.textContent);
const boxes = texts.map(t => shrink(t.getBoundingClientRect()));
const out = [];
for (let i = 0; i < texts.length; i++)
  for (let j = i + 1; j < texts.length; j++)
    if (meet(boxes[i], boxes[j])) out.push(texts[i].textContent + ' / ' + texts[j].textContent);
for (const shelf of document.querySelectorAll('#map .obstacle.shelf')) {
  const s = shrink(shelf.getBoundingClientRect());
  texts.forEach((t, i) => {
    if (t.classList.contains('robot-label') && meet(boxes[i], s)) out.push(t.textContent + ' / ' + shelf.id);
  });
}
return out;
"""


def _chrome(width: int, height: int, mobile: bool = False) -> Any:
    options = webdriver.ChromeOptions()
    assert CHROMIUM is not None and CHROMEDRIVER is not None
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={width},{height}"):
        options.add_argument(arg)
    if mobile:      # a phone's screen: the layout viewport is 980 px unless the page has a viewport tag
        options.add_experimental_option("mobileEmulation", {"deviceMetrics": {"width": width, "height": height,
                                                                              "pixelRatio": 1}})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def _both_robots_shown(driver: Any) -> bool:
    return bool(driver.find_elements(By.ID, "card-robot2")) and _robot_y(driver, "robot2") == 0.0


def test_axe_core_finds_no_serious_or_critical_violation_and_every_control_is_labelled(
        fleet_url: str, browser: Any) -> None:
    from axe_selenium_python import Axe

    browser.get(fleet_url)
    _wait(browser, "both robots on the page", _both_robots_shown)
    _operate(browser, "robot1", "op-beliefs")          # a result in the live region, as an operator leaves it
    _wait(browser, "robot1's beliefs", lambda d: "(at robot1 n00)" in _result(d))
    axe = Axe(browser)
    axe.inject()
    results = axe.run()
    bad = [(v["id"], v["impact"], [n["target"] for n in v["nodes"]][:3]) for v in results["violations"]
           if v["impact"] in ("serious", "critical")]
    assert bad == [], bad
    passed = {p["id"] for p in results["passes"]}
    assert {"color-contrast", "label", "button-name", "html-has-lang"} <= passed, passed   # axe really looked
    unlabelled = _js(browser, "[...document.querySelectorAll('input, select, textarea, button')].filter(e => "
                              "!e.labels?.length && !e.getAttribute('aria-label') && !e.textContent.trim())"
                              ".map(e => e.id)")
    assert unlabelled == []


def test_at_400_px_wide_nothing_scrolls_sideways_and_the_cards_stack(fleet_url: str) -> None:
    phone = _chrome(400, 800, mobile=True)
    try:
        phone.get(fleet_url)
        _wait(phone, "both robots on the page", _both_robots_shown)
        assert _js(phone, "window.innerWidth") == 400            # the viewport tag: not a 980 px page scaled down
        assert _js(phone, "document.documentElement.scrollWidth") <= _js(phone, "document.documentElement.clientWidth")
        one, two = (_js(phone, f"document.getElementById('card-{r}').getBoundingClientRect().toJSON()")
                    for r in ("robot1", "robot2"))
        assert one["left"] == two["left"] and two["top"] >= one["bottom"] and one["right"] <= 400
        form = _js(phone, "document.getElementById('operator').getBoundingClientRect().toJSON()")
        assert form["right"] <= 400 and form["width"] > 300
    finally:
        phone.quit()


def test_labels_legend_click_to_select_zoom_text_alternative_and_live_regions(fleet_url: str, browser: Any) -> None:
    browser.set_window_size(1366, 768)               # a laptop's screen
    browser.get(fleet_url)
    _wait(browser, "both robots on the page", _both_robots_shown)
    first = float(browser.find_element(By.ID, "time").text)
    _wait(browser, "further updates", lambda d: float(d.find_element(By.ID, "time").text) > first + 1.0)
    # The legend's "reserved" sample survives the updates that clear and redraw the map's reservations.
    sample = browser.find_element(By.ID, "legend-reserved")
    assert "reservation" in (sample.get_attribute("class") or "")
    assert "gradient" in _js(browser, "getComputedStyle(document.getElementById('legend-reserved')).backgroundImage")
    assert browser.find_element(By.ID, "node-n00").get_attribute("data-by") == "robot1"
    # No label covers another, and no robot's name sits on a shelf.
    assert browser.execute_script(_OVERLAPS) == []
    # The operator's form is on the first screen, beside the map.
    assert _js(browser, "document.getElementById('op-dispatch').getBoundingClientRect().bottom") <= _js(
        browser, "window.innerHeight")
    # Clicking a robot selects it in the form.
    assert Select(browser.find_element(By.ID, "op-robot")).first_selected_option.text == "robot1"
    browser.find_element(By.ID, "robot-robot2").click()
    assert Select(browser.find_element(By.ID, "op-robot")).first_selected_option.text == "robot2"
    assert browser.find_element(By.ID, "robot-robot2").get_attribute("aria-pressed") == "true"
    # Zoom and pan.
    browser.find_element(By.ID, "zoom-in").click()
    assert browser.find_element(By.ID, "map").get_attribute("data-zoom") == "1.50"
    view_box = "document.getElementById('map').getAttribute('viewBox')"
    before = _js(browser, view_box)
    webdriver.ActionChains(browser).move_to_element(browser.find_element(By.ID, "map")).click_and_hold() \
        .move_by_offset(60, 40).release().perform()
    assert _js(browser, view_box) != before
    browser.find_element(By.ID, "zoom-reset").click()
    assert browser.find_element(By.ID, "map").get_attribute("data-zoom") == "1.00"
    # The map in words, which the map's description points to.
    assert browser.find_element(By.ID, "map").get_attribute("aria-describedby") == "map-text"
    words = _js(browser, "document.getElementById('map-text').textContent")
    assert "robot1: at n00, idle" in words and "robot2: at n60, idle; holds n60" in words
    # Results are announced: the result is a live region, and a refusal says so in words, not only in red.
    result = browser.find_element(By.ID, "op-result")
    assert result.get_attribute("aria-live") == "polite" and result.get_attribute("role") == "status"
    assert browser.find_element(By.ID, "alerts").get_attribute("role") == "alert"
    browser.find_element(By.ID, "op-beliefs").click()
    _wait(browser, "robot2's beliefs in the live region", lambda d: "(at robot2 n60)" in _result(d))
    _operate(browser, "robot2", "op-dispatch", tasks="(fly robot2 n03)")
    _wait(browser, "the refusal in words", lambda d: _result(d).startswith("Refused: "))
    assert browser.find_element(By.CSS_SELECTOR, "#card-robot2 dd.status").text == "idle"     # status in words


def test_labels_never_overlap_while_the_robot_carries_a_box_past_the_node_names(browser: Any) -> None:
    """The forklift map, where a box waits beside node6 and is carried to node11: checked on every poll."""
    with _robot_console(*_SERVED, "--realtime", "2") as (_proc, url):
        browser.get(url)
        _wait(browser, "the box on the page", lambda d: d.find_elements(By.ID, "box-label-block1"))
        assert browser.execute_script(_OVERLAPS) == []
        _operate(browser, "robot1", "op-dispatch", tasks="(unload robot1 block1 node11)")
        seen: set[str] = set()
        polls = []

        def done_while_watching(d: Any) -> bool:
            seen.update(d.execute_script(_OVERLAPS))
            polls.append(_robot_y(d, "robot1"))
            return _task_state(d, "op-1") == "done"

        _wait(browser, "op-1 done", done_while_watching)
        assert seen == set() and len(set(polls)) > 5          # many positions seen, no label ever over another
        assert "block1" in _js(browser, "document.getElementById('map-text').textContent")


# ------------------------------------------------------------------ alerts (issue 26)

def _fleet(*extra: str) -> tuple[subprocess.Popen[str], str]:
    """fleet-demo with a dashboard, and the page's address (its first line on stdout)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", "from robot.fleet.demo import main; raise SystemExit(main())", "--dashboard",
         "127.0.0.1:0", "--view", "plain", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    line = proc.stdout.readline()
    if not line.startswith("dashboard on http://127.0.0.1:"):
        proc.kill()
        raise AssertionError(line + proc.communicate(timeout=60)[1][-3000:])
    return proc, line.split()[-1]


def _interrupt(proc: subprocess.Popen[str]) -> tuple[str, str]:
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err[-3000:]
    return out, err


def _alerts(driver: Any) -> list[dict[str, str]]:
    return _js(driver, "[...document.querySelectorAll('#alerts li')].map(li => ({kind: li.dataset.kind, "  # type: ignore[no-any-return]
                       "text: li.querySelector('.alert-text').textContent}))")


def _alert(driver: Any, kind: str, words: str) -> str | None:
    return next((a["text"] for a in _alerts(driver) if a["kind"] == kind and words in a["text"]), None)


def test_a_lost_robot_a_failed_task_and_a_refused_dispatch_raise_alerts_kept_until_acknowledged(
        browser: Any) -> None:
    import re

    proc, url = _fleet("--robots", "2", "--boxes", "0", "--realtime", "2", "--kill", "robot2@3")
    try:
        browser.get(url)
        _wait(browser, "robot2 lost, on the banner", lambda d: _alert(d, "lost", "robot2 lost at n60"))
        text = _alert(browser, "lost", "robot2 lost at n60")
        assert text is not None and re.fullmatch(r"\[\d+\.\d s\] robot2 lost at n60 \(no report for \d+\.\d s\)",
                                                 text), text
        # Its card says so and keeps nothing of a task; its marker stays where it stopped (its home, n60).
        card = browser.find_element(By.ID, "card-robot2")
        assert "lost" in (card.get_attribute("class") or "")
        assert card.find_element(By.CSS_SELECTOR, "dd.status").text.startswith("robot2 lost at n60 (no report for")
        assert card.find_element(By.CSS_SELECTOR, "dd.task").text == "-"
        assert card.find_element(By.CSS_SELECTOR, "dd.at").text == "n60 (where it stopped)"
        marker = browser.find_element(By.ID, "robot-robot2")
        assert "lost" in (marker.get_attribute("class") or "") and marker.get_attribute("data-y") == "0.000"
        # The event log says what happened, in the coordinator's words: no operator lifted anything.
        events = _js(browser, "document.getElementById('events').textContent")
        assert "robot2's lease lapsed" in events and "took it off the floor at n60" in events
        assert "operator" not in events
        failures = _js(browser, "document.getElementById('failures').textContent")
        assert re.search(r"lost \[\d+\.\d s\] robot2 lost at n60", failures), failures

        # A dispatch the fleet refuses, and a task that fails on the robot: each raises its own alert.
        _operate(browser, "robot2", "op-dispatch", tasks="(goto robot2 n66)")
        _wait(browser, "the refusal on the banner", lambda d: _alert(d, "refused", "dispatch to robot2 refused"))
        assert "gone" in (_alert(browser, "refused", "dispatch to robot2 refused") or "")
        _operate(browser, "robot1", "op-dispatch", tasks="(!putdown robot1 robot2 n00)")   # it holds nothing: no plan
        _wait(browser, "the failure on the banner", lambda d: _alert(d, "failed", "t1 failed at robot1"))
        _wait(browser, "t1 failed in the task list", lambda d: _task_state(d, "t1") == "failed")

        # Acknowledged, the lost robot's alert leaves the banner (and stays gone on a reload); Failures keeps it.
        browser.find_element(By.CSS_SELECTOR, "#alerts li[data-kind='lost'] button").click()
        assert _alert(browser, "lost", "robot2 lost") is None
        assert _alert(browser, "failed", "t1 failed at robot1") is not None
        browser.refresh()
        _wait(browser, "the page again", lambda d: _alert(d, "failed", "t1 failed at robot1"))
        assert _alert(browser, "lost", "robot2 lost") is None
        assert "robot2 lost at n60" in _js(browser, "document.getElementById('failures').textContent")
    finally:
        _interrupt(proc)


def test_the_single_robot_console_shows_a_failed_task_in_failures_and_on_the_banner(browser: Any) -> None:
    with _robot_console(*_SERVED) as (_proc, url):
        browser.get(url)
        _wait(browser, "the robot on the page", lambda d: _robot_y(d, "robot1") >= 0.0)
        _operate(browser, "robot1", "op-dispatch", tasks="(unload robot1 block1 node99)")
        _wait(browser, "op-1 failed", lambda d: _task_state(d, "op-1") == "failed")
        _wait(browser, "the failure on the banner", lambda d: _alert(d, "failed", "failed at robot1"))
        assert "failed at robot1" in _js(browser, "document.getElementById('failures').textContent")


# ------------------------------------------------------------------ the end of a run, restarts (issue 26)

def test_when_the_run_ends_the_page_says_so_disables_its_actions_and_fleet_demo_keeps_serving(
        browser: Any) -> None:
    import re

    proc, url = _fleet("--robots", "2", "--boxes", "1")
    try:
        browser.get(url)
        _wait(browser, "the run's end on the page", lambda d: d.find_element(By.ID, "run-end").is_displayed())
        headline = browser.find_element(By.CSS_SELECTOR, "#run-end .run-end-text").text
        assert re.fullmatch(r"run ended: 1/1 boxes delivered in \d+\.\d s simulated", headline), headline
        summary = browser.find_element(By.CSS_SELECTOR, "#run-end pre").text
        assert "boxes delivered: 1/1" in summary
        assert re.search(r"robots' peak RSS: robot1 [\d.]+ MiB, robot2 [\d.]+ MiB", summary), summary
        assert browser.find_element(By.ID, "link-state").text == "run ended"
        assert all(not browser.find_element(By.ID, b).is_enabled() for b in ("op-dispatch", "op-cancel", "op-beliefs"))
        assert _task_state(browser, "t1") == "delivered"
        # The shift's figures: the delivered count, the throughput drawn, the history to export with its times.
        assert browser.find_element(By.ID, "delivered").text == "1/1"
        assert re.match(r"delivered 1/1 · \d+\.\d\d boxes per simulated minute · contacts \d+ · deadlocks 0",
                        browser.find_element(By.ID, "shift-figures").text)
        assert len(_js(browser, "document.getElementById('throughput-line').getAttribute('points')").split()) == 4
        from urllib.parse import unquote
        csv = unquote(_js(browser, "document.getElementById('export-csv').href").partition(",")[2]).splitlines()
        assert csv[0] == "id,robot,state,what,created_s,started_s,ended_s" and len(csv) == 2, csv
        row = csv[1].split(",")
        assert row[0] == "t1" and row[2] == "delivered" and float(row[4]) <= float(row[5]) <= float(row[6])
        history = json.loads(unquote(_js(browser, "document.getElementById('export-json').href").partition(",")[2]))
        assert [(h["id"], h["state"]) for h in history] == [("t1", "delivered")]
        assert history[0]["ended_s"] == float(row[6])
        # The page stays up after the run: reloaded, it still shows the result, and fleet-demo still runs.
        browser.refresh()
        _wait(browser, "the result after a reload", lambda d: d.find_element(By.ID, "run-end").is_displayed())
        assert proc.poll() is None
    finally:
        out, err = _interrupt(proc)
    assert proc.returncode == 0, err[-3000:]
    assert f"the run is over; the console stays on {url} until Ctrl-C" in err
    assert out.startswith("fleet: 2 robots, 1 box on warehouse") and "boxes delivered: 1/1" in out
    _wait(browser, "the page to see its server gone", lambda d: d.find_element(By.ID, "link-state").text
          == "run ended; the console's server has stopped")


def test_after_a_restart_on_the_same_port_the_page_reloads_the_scene(browser: Any) -> None:
    first, url = _fleet("--robots", "3", "--boxes", "0")
    try:
        browser.get(url)
        _wait(browser, "robot3 on the page", lambda d: d.find_elements(By.ID, "card-robot3"))
    finally:
        _interrupt(first)
    port = url.rstrip("/").rpartition(":")[2]
    _wait(browser, "the page to see its server gone",
          lambda d: _js(d, "document.getElementById('link-state').textContent") == "reconnecting")
    second, again = _fleet("--robots", "2", "--boxes", "0", "--dashboard", f"127.0.0.1:{port}")
    try:
        assert again == url
        _wait(browser, "the new fleet's scene", lambda d: _js(   # one read: the page reloads under the test
            d, "document.getElementById('link-state')?.textContent === 'live' && "
               "!!document.getElementById('card-robot2') && !document.getElementById('card-robot3')"))
        assert not browser.find_elements(By.ID, "robot-robot3")
        assert [o.text for o in Select(browser.find_element(By.ID, "op-robot")).options] == ["robot1", "robot2"]
    finally:
        _interrupt(second)


def test_the_robots_console_stays_up_after_its_run_and_says_how_it_ended(browser: Any) -> None:
    import re

    with _robot_console("--onboard-fallback", "--task", "(unload robot1 block1 node11)", "--realtime", "4") as (
            proc, url):
        browser.get(url)
        _wait(browser, "the run's end on the page", lambda d: _js(
            d, "!document.getElementById('run-end').hidden"))
        headline = browser.find_element(By.CSS_SELECTOR, "#run-end .run-end-text").text
        assert re.fullmatch(r"run ended: robot1 did 1 job \(1 done, 0 failed, 0 cancelled\) in \d+\.\d s simulated",
                            headline), headline
        assert browser.find_element(By.ID, "link-state").text == "run ended"
        assert not browser.find_element(By.ID, "op-dispatch").is_enabled()
        assert proc.poll() is None                   # the robot's run is over, its page is not
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-3000:]
    assert "Traceback" not in err
    assert f"robot: the run is over; the console stays on {url} until Ctrl-C" in err
    assert "robot: 1 job, 0 failed" in out


# ------------------------------------------------------------------ truthful state (issue 26)

def test_a_dispatch_naming_what_the_fleet_lacks_is_refused_at_once_and_a_cancel_answers_in_words(
        fleet_url: str, browser: Any) -> None:
    browser.get(fleet_url)
    _wait(browser, "both robots on the page", _both_robots_shown)
    _operate(browser, "robot1", "op-dispatch", tasks="(goto robot1 n99)")
    _wait(browser, "the refusal", lambda d: _result(d).startswith("Refused: "))
    assert "expected a node of the map warehouse (n00 ... n66, 28 nodes), found n99" in _result(browser)
    assert _alert(browser, "refused", "dispatch to robot1 refused: expected a node of the map") is not None
    _operate(browser, "robot1", "op-dispatch", tasks="(deliver robot1 box7 n06 n40)")
    _wait(browser, "the box's refusal", lambda d: "expected a box of the fleet (none on the floor now), found box7"
          in _result(d))
    _operate(browser, "robot1", "op-cancel", ident="t9")
    _wait(browser, "the cancel's refusal", lambda d: "expected a task of the fleet (none yet), found t9" in _result(d))
    assert _fleet_state(fleet_url)["tasks"] == []                 # nothing was sent to any robot
    # A moving robot's card says where it leaves from and where it goes; a cancel is answered in words.
    _operate(browser, "robot2", "op-dispatch", tasks="(goto robot2 n66)")
    _wait(browser, "robot2 leaving a node for the next", lambda d: _js(
        d, "document.querySelector('#card-robot2 dd.at').textContent").startswith("leaving n6"))
    _operate(browser, "robot2", "op-cancel", ident="t1")
    _wait(browser, "the cancel in words", lambda d: _result(d).startswith("robot2 cancelled t1"))
    _wait(browser, "t1 cancelled", lambda d: _task_state(d, "t1") == "cancelled")


# ------------------------------------------------------------------ blocking on the map (issue 26)

def test_a_waiting_robots_wanted_route_is_drawn_with_who_holds_it(fleet_url: str, browser: Any) -> None:
    import re

    browser.get(fleet_url)
    _wait(browser, "both robots on the page", _both_robots_shown)
    _operate(browser, "robot2", "op-dispatch", tasks="(goto robot2 n40)")
    _wait(browser, "robot2 on n40", lambda d: _task_state(d, "t1") == "done")
    _operate(browser, "robot1", "op-dispatch", tasks="(goto robot1 n40)")      # robot2 stands on n40
    _wait(browser, "robot1 waiting for robot2", lambda d: _js(
        d, "document.querySelector('#card-robot1 dd.waiting').textContent") == "for robot2 (it holds n40)")
    wanted = _js(browser, "[...document.querySelectorAll('#map .wanted')].map(e => e.id + '/' + "
                          "e.dataset.wantedBy + '/' + (e.dataset.heldBy || ''))")
    assert "node-n40/robot1/robot2" in wanted and "track-n20~n40/robot1/" in wanted, wanted
    assert _js(browser, "document.getElementById('track-n20~n40').style.strokeDasharray") == "6, 4"
    assert browser.find_element(By.CSS_SELECTOR, "#card-robot1 dd.step").text == "not started: waiting"
    assert not browser.find_elements(By.CSS_SELECTOR, "#card-robot1 ol.plan li.current")
    # Who holds what it wants, on the map itself (each wanted node's and track's title) and in the map in words.
    assert _js(browser, "document.querySelector('#node-n40 > title.wanted-note')?.textContent") \
        == "n40: wanted by robot1; held by robot2"
    assert _js(browser, "document.getElementById('track-n20~n40').querySelector('title.wanted-note')?.textContent") \
        == "n20~n40: wanted by robot1"
    _wait(browser, "the wait in the map in words", lambda d: re.search(
        r"robot1: at n00, waiting for robot2; holds n00; wants [^;]*n20~n40, n40 \(robot2 holds n40\)",
        _js(d, "document.getElementById('map-text').textContent")))
    # The per-robot timeline: robot1's wait, open while it lasts, a bar on its row and in words.
    _wait(browser, "robot1's wait on the timeline", lambda d: _js(
        d, "document.getElementById('wait-robot1-1')?.getAttribute('class')") == "span wait open")
    assert not browser.find_elements(By.CSS_SELECTOR, "#timeline rect.span.wait[id^='wait-robot2']")
    words = _js(browser, "[...document.querySelectorAll('#timeline-text li')].map(li => li.textContent)")
    assert any(w.startswith("robot1: ") and re.search(r"waited \d+\.\d-now s", w) for w in words), words
    began = float(re.search(r"robot1 waited for a route (\d+\.\d)-now s", _js(
        browser, "document.querySelector('#wait-robot1-1 > title').textContent")).group(1))  # type: ignore[union-attr]
    _operate(browser, "robot1", "op-cancel", ident="t2")
    _wait(browser, "the wanted route gone", lambda d: not _js(d, "document.querySelectorAll('#map .wanted').length"))
    # Its wait ended with the cancel: the bar stays, closed, from when it began to when it ended.
    _wait(browser, "robot1's wait closed", lambda d: _js(
        d, "document.getElementById('wait-robot1-1')?.getAttribute('class')") == "span wait")
    ended = re.search(r"robot1 waited for a route (\d+\.\d)-(\d+\.\d) s", _js(
        browser, "document.querySelector('#wait-robot1-1 > title').textContent"))
    assert ended is not None and float(ended.group(1)) == began < float(ended.group(2)), ended
    width = float(_js(browser, "document.getElementById('wait-robot1-1').getAttribute('width')"))
    assert width > 1.0                                   # drawn as long as it lasted, not a dot


# ------------------------------------------------------------------ the task life cycle (issue 26)

def _whole_page_shot(driver: Any, shot: Path) -> None:
    """The whole page, not only the window (Chromium's DevTools capture beyond the viewport), as PNG.

    Kept at ``$DASHBOARD_SCREENSHOT`` too when that is set (docs/dashboard.png is taken so).
    """
    import base64

    size = driver.execute_cdp_cmd("Page.getLayoutMetrics", {})["cssContentSize"]
    picture = driver.execute_cdp_cmd("Page.captureScreenshot", {
        "format": "png", "captureBeyondViewport": True,
        "clip": {"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1}})
    shot.write_bytes(base64.b64decode(picture["data"]))
    assert shot.stat().st_size > 10_000
    if os.environ.get("DASHBOARD_SCREENSHOT"):
        shutil.copyfile(shot, os.environ["DASHBOARD_SCREENSHOT"])


def test_a_task_goes_announced_in_progress_delivered_in_words_and_styles_with_its_times(browser: Any,
                                                                                      tmp_path: Path) -> None:
    import re

    proc, url = _fleet("--robots", "2", "--boxes", "2", "--realtime", "1")
    try:
        browser.get(url)
        seen: list[dict[str, Any]] = []

        def delivered(d: Any) -> bool:
            row = _js(d, "(() => { const tr = document.getElementById('task-t1'); if (!tr) return null;"
                         " const cell = tr.querySelector('td.task-state'); const style = getComputedStyle(cell);"
                         " return {cls: tr.className, word: cell.textContent, life: cell.title,"
                         " weight: style.fontWeight, border: style.borderBottomStyle,"
                         " start: tr.children[3].textContent, end: tr.children[4].textContent}; })()")
            if row is not None and (not seen or seen[-1]["cls"] != row["cls"]):
                seen.append(row)
            return row is not None and row["cls"] == "delivered"

        _wait(browser, "t1 delivered", delivered)
        _whole_page_shot(browser, tmp_path / "dashboard.png")     # the README's picture, with DASHBOARD_SCREENSHOT
        classes = [r["cls"] for r in seen]
        # The robot's own STATUS naming t1 makes it "in progress", distinct from its award (the page may
        # open after its announcement: that is in its life, below, which the console keeps unwatched too).
        assert "in-progress" in classes and classes.index("in-progress") < classes.index("delivered"), classes
        by = {r["cls"]: r for r in seen}
        progress = by["in-progress"]
        assert progress["word"] == "in progress" and progress["weight"] == "700", progress
        assert progress["start"] != "-" and progress["end"] == "-", progress
        done = by["delivered"]
        assert float(done["start"]) <= float(done["end"]), done
        # Its life, state by state with the time each began, in order, on the state cell.
        life = [part.split(" at ")[0] for part in done["life"].split(", ")]
        assert life[0] == "pending" or life[0] == "announced", done["life"]
        assert life.index("announced") < life.index("in progress") < life.index("delivered"), done["life"]
        assert all(re.fullmatch(r".+ at \d+\.\d s", part) for part in done["life"].split(", ")), done["life"]
        # Each state of the life cycle has a look of its own (tried on a row of each, in the page's table).
        looks = _js(browser, "['announced', 'awarded', 'in-progress', 'delivered', 'failed', 'cancelled'].map(c => {"
                             " const tr = document.createElement('tr'); tr.className = c;"
                             " const td = document.createElement('td'); td.className = 'task-state';"
                             " td.textContent = c;"
                             " tr.appendChild(td); document.querySelector('#tasks tbody').appendChild(tr);"
                             " const s = getComputedStyle(td); const look = [s.color, s.fontWeight, s.fontStyle,"
                             " s.backgroundColor, s.borderBottomStyle, s.textDecorationLine].join(' '); tr.remove();"
                             " return look; })")
        assert len(set(looks)) == 6, looks
        # The per-robot timeline: t1's bar on its robot's row, from its start to its end; said in words too.
        robot = _js(browser, "document.getElementById('task-t1').children[1].textContent")
        _wait(browser, "t1 on the timeline", lambda d: _js(d, f"!!document.getElementById('span-{robot}-t1')"))
        assert "delivered" in _js(browser, f"document.getElementById('span-{robot}-t1').getAttribute('class')")
        words = _js(browser, "[...document.querySelectorAll('#timeline-text li')].map(li => li.textContent)")
        assert any(w.startswith(f"{robot}: ") and re.search(r"t1 delivered \d+\.\d-\d+\.\d s", w) for w in words), words
        # The JSON export carries the same life.
        from urllib.parse import unquote
        exported = json.loads(unquote(_js(browser, "document.getElementById('export-json').href").partition(",")[2]))
        t1 = next(t for t in exported if t["id"] == "t1")
        assert [c["state"] for c in t1["states"]][-1] == "delivered", t1
    finally:
        _interrupt(proc)


# ------------------------------------------------------------------ pickers from the map (issue 26)

def test_the_dispatch_form_picks_nodes_and_boxes_from_the_map_and_the_server_still_checks(browser: Any) -> None:
    # Six boxes at half the wall clock's pace: the run (whose end disables the pickers' buttons) lasts minutes,
    # however slow the test's own steps.
    proc, url = _fleet("--robots", "2", "--boxes", "6", "--realtime", "0.5")
    try:
        browser.get(url)
        _wait(browser, "the live stream", lambda d: d.find_element(By.ID, "link-state").text == "live")
        scene = json.loads(urllib.request.urlopen(url + "api/scene", timeout=30).read())
        # The node picker: every node of the scene, labelled; the box picker: the run's box.
        nodes = [o.get_attribute("value") for o in Select(browser.find_element(By.ID, "op-node")).options]
        assert nodes == sorted(n["id"] for n in scene["nodes"]) and len(nodes) == 28
        assert scene["boxes"] and [o.get_attribute("value") for o in
                                   Select(browser.find_element(By.ID, "op-box")).options] == scene["boxes"]
        for picker in ("op-node", "op-box"):
            label = _js(browser, f"document.getElementById('{picker}').closest('label').textContent.trim()")
            assert label.startswith(("node", "box")), label
        # Picking writes the task: robot1 and n03 make (goto robot1 n03), a second pick its own line.
        Select(browser.find_element(By.ID, "op-robot")).select_by_value("robot1")
        browser.find_element(By.ID, "op-tasks").clear()
        Select(browser.find_element(By.ID, "op-node")).select_by_value("n03")
        browser.find_element(By.ID, "op-add-goto").click()
        Select(browser.find_element(By.ID, "op-node")).select_by_value("n00")
        browser.find_element(By.ID, "op-add-goto").click()
        assert browser.find_element(By.ID, "op-tasks").get_attribute("value") == "(goto robot1 n03)\n(goto robot1 n00)"
        # A box picked goes in where the cursor is.
        box = scene["boxes"][0]
        tasks = browser.find_element(By.ID, "op-tasks")
        tasks.clear()
        tasks.send_keys("(unload robot1  n06)")
        browser.execute_script("document.getElementById('op-tasks').setSelectionRange(15, 15);")
        Select(browser.find_element(By.ID, "op-box")).select_by_value(box)
        browser.find_element(By.ID, "op-insert-box").click()
        assert tasks.get_attribute("value") == f"(unload robot1 {box} n06)"
        # The pickers only write; the server still checks: a picker tampered with to offer n99 is refused at once.
        tasks.clear()
        browser.execute_script("const o = document.querySelector('#op-node option'); o.value = 'n99';"
                               " o.textContent = 'n99'; document.getElementById('op-node').value = 'n99';")
        browser.find_element(By.ID, "op-add-goto").click()
        browser.find_element(By.ID, "op-dispatch").click()
        _wait(browser, "the refusal",
              lambda d: d.find_element(By.ID, "op-result").get_attribute("data-outcome") == "error")
        assert "expected a node of the map" in _result(browser) and "n99" in _result(browser), _result(browser)
    finally:
        _interrupt(proc)


# ------------------------------------------------------------------ a busy robot's queue (issue 26)

def _task_cells(driver: Any, task: str) -> list[str] | None:
    return _js(driver, f"(() => {{ const tr = document.getElementById('task-{task}'); "  # type: ignore[no-any-return]
                       "return tr ? [...tr.children].map(td => td.textContent) : null; })()")


def test_a_busy_robot_queues_the_operators_tasks_in_order_says_their_place_and_runs_them_when_free(
        fleet_url: str, browser: Any) -> None:
    browser.get(fleet_url)
    _wait(browser, "both robots on the page", _both_robots_shown)
    # robot2 is kept busy for as long as the test needs: its t2 waits for n40, where robot1 stands (no race
    # with the robots' speed, however slow the test's own steps).
    _operate(browser, "robot1", "op-dispatch", tasks="(goto robot1 n40)")
    _wait(browser, "robot1 on n40", lambda d: _task_state(d, "t1") == "done")
    _operate(browser, "robot2", "op-dispatch", tasks="(goto robot2 n40)")
    _wait(browser, "the dispatch's answer", lambda d: _result(d) == "t2 sent to robot2")
    _wait(browser, "robot2 waiting for robot1", lambda d: _js(
        d, "document.querySelector('#card-robot2 dd.waiting').textContent") == "for robot1 (it holds n40)")
    # robot2 is busy: each job is queued behind t2, in order, and the answer says its place.
    _operate(browser, "robot2", "op-dispatch", tasks="(goto robot2 n61)")
    _wait(browser, "the first queued", lambda d: _result(d).startswith("t3 queued for robot2, place 1"))
    _operate(browser, "robot2", "op-dispatch", tasks="(goto robot2 n62)\n(goto robot2 n60)")
    _wait(browser, "the second queued", lambda d: _result(d).startswith("t4 queued for robot2, place 2"))
    assert _result(browser) == "t4 queued for robot2, place 2: it runs when robot2 is free"
    _wait(browser, "both in the task list, with their places", lambda d: [
        (_task_cells(d, t) or ["", "", ""])[2] for t in ("t3", "t4")] == ["queued, place 1", "queued, place 2"])
    assert _task_state(browser, "t4") == "queued"
    _wait(browser, "robot2's card to list its queue",
          lambda d: d.find_element(By.CSS_SELECTOR, "#card-robot2 dd.queue").text == "t3, t4")
    # Cancelled where it waits: t3 never reaches the robot, and t4 moves up.
    _operate(browser, "robot2", "op-cancel", ident="t3")
    _wait(browser, "the withdrawal in words",
          lambda d: _result(d) == "t3 taken off robot2's queue: cancelled before it began")
    _wait(browser, "t3 cancelled, t4 first", lambda d: _task_state(d, "t3") == "cancelled"
          and (_task_cells(d, "t4") or ["", "", ""])[2] == "queued, place 1")
    assert (_task_cells(browser, "t3") or [])[3] == "-"                      # it never began
    _wait(browser, "the event log to say so", lambda d: "t3 taken off robot2's queue by the operator" in _js(
        d, "document.getElementById('events').textContent"))
    assert _task_state(browser, "t2") in ("awarded", "in-progress")          # robot2 still waits in t2
    # robot2 is free once its t2 ends (cancelled at the robot, where it runs): then t4 runs, to its end.
    _operate(browser, "robot2", "op-cancel", ident="t2")
    _wait(browser, "t2 cancelled", lambda d: _result(d).startswith("robot2 cancelled t2"))
    _wait(browser, "t4 done", lambda d: _task_state(d, "t4") == "done")
    t2, t4 = _task_cells(browser, "t2") or [], _task_cells(browser, "t4") or []
    assert t2[2] == "cancelled" and float(t2[4]) <= float(t4[3]) <= float(t4[4]), (t2, t4)
    life = _js(browser, "document.querySelector('#task-t4 td.task-state').title")
    assert life.startswith("queued at ") and "done at " in life, life
    assert browser.find_element(By.CSS_SELECTOR, "#card-robot2 dd.queue").text == "-"
    assert _task_state(browser, "t3") == "cancelled"
    events = _js(browser, "document.getElementById('events').textContent")
    assert "t4 sent to robot2, its turn come" in events and "t3 sent to robot2" not in events


#: Posts each [path, body] in turn, as the page does (its origin, JSON), each after the last one's answer;
#: calls back with the answers.
_SEND_IN_TURN = """
const [asks, done] = arguments;
(async () => {
  const answers = [];
  for (const [path, body] of asks) {
    const reply = await fetch(path, {method: "POST", headers: {"Content-Type": "application/json"},
                                     body: JSON.stringify(body)});
    answers.push(await reply.json());
  }
  done(answers);
})();
"""


def test_the_single_robot_console_follows_each_jobs_life_with_times_as_the_fleets_does(browser: Any) -> None:
    """One robot: a job sent, queued at the robot behind another (its place), in progress, done or cancelled."""
    import re

    with _robot_console(*_SERVED, "--realtime", "2") as (_proc, url):
        browser.get(url)
        _wait(browser, "the robot on the page", lambda d: _robot_y(d, "robot1") >= 0.0)
        # Three jobs and a cancel, sent one after the other as the page sends them, in milliseconds: op-1 runs
        # for many simulated seconds, so op-2 and op-3 wait in the robot's queue behind it (the robot's own),
        # and op-2 is cancelled there. The console follows them from the robot's frames, watched or not.
        browser.set_script_timeout(WAIT_S)
        answers = browser.execute_async_script(_SEND_IN_TURN, [
            ["/api/dispatch", {"robot": "robot1", "tasks": "(unload robot1 block1 node11)"}],
            ["/api/dispatch", {"robot": "robot1", "tasks": "(goto robot1 node2)"}],
            ["/api/dispatch", {"robot": "robot1", "tasks": "(goto robot1 node1)"}],
            ["/api/cancel", {"robot": "robot1", "id": "op-2"}]])
        assert [a.get("task") for a in answers[:3]] == ["op-1", "op-2", "op-3"], answers
        assert "error" not in answers[3], answers
        _wait(browser, "op-1 in progress", lambda d: _task_state(d, "op-1") in ("in-progress", "done"))
        _wait(browser, "op-2 cancelled", lambda d: _task_state(d, "op-2") == "cancelled")
        assert (_task_cells(browser, "op-2") or [])[3] == "-"                 # it never began
        _wait(browser, "op-3 done", lambda d: _task_state(d, "op-3") == "done")
        one, three = _task_cells(browser, "op-1") or [], _task_cells(browser, "op-3") or []
        assert one[2] == "done" and float(one[3]) <= float(one[4]) <= float(three[3]) <= float(three[4]), (one, three)
        life = _js(browser, "document.querySelector('#task-op-1 td.task-state').title")
        assert [part.split(" at ")[0] for part in life.split(", ")][-2:] == ["in progress", "done"], life
        life = _js(browser, "document.querySelector('#task-op-3 td.task-state').title")
        parts = [part.split(" at ")[0] for part in life.split(", ")]
        assert parts[0] == "sent" and parts[1].startswith("queued (place "), life
        assert parts[-2:] == ["in progress", "done"], life
        assert all(re.fullmatch(r".+ at \d+\.\d s", part) for part in life.split(", ")), life
        # A job the robot cannot do fails, with its times, and reaches the Failures panel and the banner.
        _operate(browser, "robot1", "op-dispatch", tasks="(unload robot1 block1 node99)")
        _wait(browser, "the dispatch's answer", lambda d: _result(d).endswith(" sent to robot1")
              and not _result(d).startswith("op-3"))
        failing = _result(browser).split()[0]            # the cancel had an id of its own
        _wait(browser, f"{failing} failed", lambda d: _task_state(d, failing) == "failed")
        assert (_task_cells(browser, failing) or ["", "", "", "", "-"])[4] != "-"
        _wait(browser, "the failure on the banner", lambda d: _alert(d, "failed", f"{failing} failed at robot1"))
        assert "failed at robot1" in _js(browser, "document.getElementById('failures').textContent")


def test_a_task_a_lost_robot_leaves_is_on_both_robots_rows_of_the_timeline(browser: Any) -> None:
    """robot2 wins t1 and is killed on its way; robot1 takes t1 over: each robot's row shows its own part."""
    import re

    proc, url = _fleet("--robots", "2", "--boxes", "1", "--realtime", "4", "--kill", "robot2@8")
    try:
        browser.get(url)
        _wait(browser, "the run's end", lambda d: d.find_element(By.ID, "run-end").is_displayed())
        assert _task_state(browser, "t1") == "delivered"
        assert _js(browser, "document.getElementById('task-t1').children[1].textContent") == "robot1"
        classes = {r: _js(browser, f"document.getElementById('span-{r}-t1')?.getAttribute('class')")
                   for r in ("robot1", "robot2")}
        assert classes == {"robot1": "span task delivered", "robot2": "span task lost"}, classes
        words = " | ".join(li.text for li in browser.find_elements(By.CSS_SELECTOR, "#timeline-text li"))
        lost = re.search(r"robot2: t1 lost (\d+\.\d)-(\d+\.\d) s", words)
        taken = re.search(r"robot1: t1 delivered (\d+\.\d)-(\d+\.\d) s", words)
        assert lost is not None and taken is not None, words
        assert float(lost.group(1)) < 8.0 <= float(lost.group(2)) <= float(taken.group(1)) < float(taken.group(2))
        # The task's start is robot1's, who delivered it, not robot2's, who began it first.
        assert _js(browser, "document.getElementById('task-t1').children[3].textContent") == taken.group(1)
    finally:
        _interrupt(proc)
