"""The 3D viewer: the exported page, the command, and the page in a real (headless) Chromium."""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import json
import math
import re
import sys
import threading
import urllib.request
from http.server import ThreadingHTTPServer
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import with_shield_flags
from liftpath.cli import app
from liftpath.crane.params import crane_params
from liftpath.crane.parts import crane_boxes
from liftpath.files import atomic_write
from liftpath.liftplan import (
    CraneTrack,
    LiftPlan,
    clearance_timeline,
    lifted_modules,
    plan_to_dict,
    sample_track,
    save_plan,
    scene_for_plan,
    scripted_plan,
    timeline_to_dict,
)
from liftpath.site.casestudy import case_study
from liftpath.viewer import export_page
from liftpath.viewer.page import ASSETS

# One pytest worker runs this file and test_storey: their session fixture plans the storey once.
pytestmark = pytest.mark.xdist_group("storey")

CHROMIUM = Path("/usr/bin/chromium")
SCREENSHOT = Path(__file__).resolve().parents[1] / "out" / "viewer-test" / "screenshot.png"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # WebGL without a GPU: ANGLE on SwiftShader, Chromium's software renderer
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
VIEWPORT = {"width": 1280, "height": 760}


@pytest.fixture(scope="module")
def site():
    return case_study()


@pytest.fixture(scope="module")
def plan(site):
    return scripted_plan(site)


@pytest.fixture(scope="module")
def page_file(site, plan, tmp_path_factory):
    path = tmp_path_factory.mktemp("viewer") / "view.html"
    atomic_write(path, export_page(site, plan, "scripted demonstration"))
    return path


def embedded_data(text):
    match = re.search(r'<script type="application/json" id="liftpath-data">(.*?)</script>', text)
    return json.loads(match.group(1))


# THE EXPORTED PAGE


def test_the_exported_page_embeds_the_plan_and_its_recomputed_clearances(site, plan, page_file):
    data = embedded_data(page_file.read_text())
    assert data["plan"] == json.loads(json.dumps(plan_to_dict(plan)))
    timeline = clearance_timeline(scene_for_plan(site, plan), plan)
    assert data["clearance"] == json.loads(json.dumps(timeline_to_dict(timeline)))
    assert [c["id"] for c in data["site"]["cranes"]] == ["TC1", "TC2"]
    assert {lift["module"] for lift in data["site"]["lifts"]} == {"9578", "30330"}


SHIELDED_STAMPS = slice(40, 60)
"""TC1's flagged stamps: the shield changed its command from 19.5 s (t[39]) to 29.5 s (t[59])"""


@pytest.fixture(scope="module")
def shielded_plan(plan):
    flags = np.zeros(len(plan.cranes[0].t), bool)
    flags[SHIELDED_STAMPS] = True
    return with_shield_flags(plan, flags)


@pytest.fixture(scope="module")
def shielded_page_file(site, shielded_plan, tmp_path_factory):
    path = tmp_path_factory.mktemp("viewer") / "shielded.html"
    atomic_write(path, export_page(site, shielded_plan, "guarded plan"))
    return path


def test_the_exported_page_carries_each_cranes_shield_flags(shielded_plan, shielded_page_file):
    data = embedded_data(shielded_page_file.read_text())
    tc1, tc2 = data["plan"]["cranes"]
    assert tc1["shielded"] == shielded_plan.cranes[0].shielded.tolist()
    assert sum(tc1["shielded"]) == 20 and tc2["shielded"] == [False] * len(tc2["t_s"])
    assert data["plan"]["metrics"]["shield_interventions"] == 20


def test_a_plan_without_a_shield_carries_no_shield_flags(page_file):
    data = embedded_data(page_file.read_text())
    assert all("shielded" not in c for c in data["plan"]["cranes"])


def test_the_exported_page_is_self_contained_and_loads_nothing_over_the_network(page_file):
    text = page_file.read_text()
    assert not re.search(r"<script[^>]+\bsrc\s*=", text), "external script"
    assert not re.search(r"<link\b", text), "linked resource"
    loads = "|".join(
        [
            r"""(\bsrc|\bhref)\s*=\s*["']?\s*(https?:)?//""",
            r"""url\(\s*["']?(https?:)?//""",
            r"""\bimport\s*\(?\s*["'](https?:)?//""",
            r"""from\s*["'](https?:)?//""",
            r"""fetch\(\s*["'](https?:)?//""",
        ]
    )
    assert not re.search(loads, text), re.search(loads, text)
    importmap = json.loads(re.search(r'<script type="importmap">(.*?)</script>', text).group(1))
    assert set(importmap["imports"]) >= {"three", "three/core", "liftpath/cranes.js"}
    for url in importmap["imports"].values():
        assert url.startswith("data:text/javascript;base64,")
        source = base64.b64decode(url.split(",", 1)[1]).decode()
        assert not re.search(loads, source)
        assert not re.search(r"""from\s*["']\.""", source), "relative import in a data: module"


def test_the_vendored_three_js_is_the_pinned_release_unmodified():
    vendor = ASSETS / "vendor" / "three"
    notes = (vendor / "VENDOR.md").read_text()
    sums = dict((name, digest) for digest, name in re.findall(r"([0-9a-f]{64})\s+(\S+)", notes))
    assert set(sums) == {"three.module.js", "three.core.js", "OrbitControls.js", "LICENSE"}
    for name, digest in sums.items():
        assert hashlib.sha256((vendor / name).read_bytes()).hexdigest() == digest, name
    version = re.search(r"three \*\*0\.(\d+)\.\d+\*\*", notes).group(1)
    assert f"const REVISION = '{version}';" in (vendor / "three.core.js").read_text()


# THE COMMAND

runner = CliRunner()


def test_view_export_writes_the_page_for_a_plan_file(plan, tmp_path):
    plan_path = save_plan(plan, tmp_path / "plan.json")
    out = tmp_path / "site" / "view.html"
    result = runner.invoke(app, ["view", str(plan_path), "--export", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output
    assert embedded_data(out.read_text())["source"] == "plan.json"


def run_main(monkeypatch, capsys, *args):
    """The installed entry point (LiftpathError: one line, exit 2): exit code, stdout, stderr."""
    from liftpath.cli import main

    monkeypatch.setattr(sys, "argv", ["liftpath", *map(str, args)])
    with pytest.raises(SystemExit) as info:
        main()
    captured = capsys.readouterr()
    return info.value.code, captured.out, captured.err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, r"missing\.json: cannot read: No such file"),
        ("{", r"plan\.json: not valid JSON"),
        ('{"format": "liftpath-plan/1"}', r"plan\.json: site: missing"),
    ],
)
def test_view_of_a_missing_or_bad_plan_says_what_is_wrong_in_one_line(
    monkeypatch, capsys, tmp_path, content, message
):
    path = tmp_path / ("missing.json" if content is None else "plan.json")
    if content is not None:
        path.write_text(content)
    out = tmp_path / "view.html"
    code, _, err = run_main(monkeypatch, capsys, "view", path, "--export", out)
    assert code == 2
    assert err.startswith("liftpath: error: ") and err.count("\n") == 1, err
    assert re.search(message, err), err
    assert not out.exists()


def test_view_of_a_plan_for_another_site_is_refused_with_a_hint(
    monkeypatch, capsys, plan, tmp_path
):
    path = save_plan(dataclasses.replace(plan, site="another site"), tmp_path / "plan.json")
    code, _, err = run_main(monkeypatch, capsys, "view", path, "--export", tmp_path / "x.html")
    assert code == 2
    assert "plan.json: site: the plan is for 'another site'" in err and "--site" in err
    assert not (tmp_path / "x.html").exists()


def test_view_export_to_a_place_that_cannot_be_written_says_so(monkeypatch, capsys, plan, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    plan_path = save_plan(plan, tmp_path / "plan.json")
    code, _, err = run_main(monkeypatch, capsys, "view", plan_path, "--export", blocker / "v.html")
    assert code == 2 and "--export" in err and "cannot write" in err and err.count("\n") == 1


def test_view_serves_the_page_on_localhost_and_opens_it(plan, tmp_path, monkeypatch):
    fetched: dict[str, object] = {}

    def fake_open(url):  # what the browser would do: load the page once
        def load():
            with urllib.request.urlopen(url, timeout=30) as response:
                fetched["status"], fetched["body"] = response.status, response.read().decode()

        fetched["url"] = url
        fetched["thread"] = threading.Thread(target=load)
        fetched["thread"].start()

    monkeypatch.setattr("liftpath.commands.view.webbrowser.open", fake_open)
    monkeypatch.setattr(ThreadingHTTPServer, "serve_forever", lambda self: self.handle_request())
    result = runner.invoke(app, ["view", str(save_plan(plan, tmp_path / "plan.json"))])
    fetched["thread"].join(30)
    assert result.exit_code == 0, result.output
    assert re.match(r"http://127\.0\.0\.1:\d+/$", fetched["url"])
    assert f"serving the viewer at {fetched['url']}" in result.output
    assert fetched["status"] == 200
    assert embedded_data(fetched["body"])["plan"]["method"] == "scripted"


# IN A REAL BROWSER


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not CHROMIUM.exists():
        pytest.skip(f"no Chromium at {CHROMIUM}: install Debian's chromium (.ci/run does)")
    from playwright.sync_api import sync_playwright

    profile = tmp_path_factory.mktemp("chromium-profile")  # a fresh --user-data-dir
    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(profile),
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_FLAGS,
            viewport=VIEWPORT,
        )
        yield context
        context.close()


def open_viewer(browser, path):
    """A page showing the viewer, the URLs it asked for, and its errors."""
    page = browser.new_page()
    asked, errors = [], []
    page.on("request", lambda r: asked.append(r.url))
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.route(re.compile(r"^https?://"), lambda route: route.abort())
    page.goto(path.as_uri())
    page.wait_for_function("window.liftpath && (window.liftpath.ready || window.liftpath.error)")
    assert page.evaluate("window.liftpath.error || null") is None
    assert errors == []
    return page, asked


CANVAS_STATS = """async () => {
  const url = document.querySelector('#scene canvas').toDataURL('image/png');
  const img = new Image();
  await new Promise((ok) => { img.onload = ok; img.src = url; });
  const c = document.createElement('canvas');
  c.width = img.width; c.height = img.height;
  const ctx = c.getContext('2d');
  ctx.drawImage(img, 0, 0);
  const px = ctx.getImageData(0, 0, c.width, c.height).data;
  const colours = new Set();
  let unlike = 0;
  for (let i = 0; i < px.length; i += 4) {
    colours.add((px[i] >> 3) << 10 | (px[i + 1] >> 3) << 5 | (px[i + 2] >> 3));
    if (Math.abs(px[i] - px[0]) + Math.abs(px[i + 1] - px[1]) + Math.abs(px[i + 2] - px[2]) > 24)
      unlike++;
  }
  const sample = Array.from(px.filter((_, i) => i % 4096 === 0));
  return {colours: colours.size, unlike: unlike / (px.length / 4), pixels: sample};
}"""


def scrub_to(page, fraction):
    """Click the timeline where a user would, ``fraction`` of the way along."""
    box = page.locator("#timeline").bounding_box()
    page.mouse.click(box["x"] + 8 + fraction * (box["width"] - 16), box["y"] + box["height"] / 2)
    return page.evaluate("window.liftpath.time()")


def test_the_viewer_draws_the_site_and_the_scrubber_moves_the_cranes_and_the_panel(
    browser, page_file, plan, tmp_path
):
    page, asked = open_viewer(browser, page_file)
    assert page.evaluate("window.liftpath.gl()")  # a WebGL context exists
    first = page.evaluate(CANVAS_STATS)
    assert first["colours"] > 40 and first["unlike"] > 0.2, "the canvas is blank"

    t_a = scrub_to(page, 0.1)
    a = page.evaluate("[0, 1].map(k => window.liftpath.drawnBoxes(k))")
    panel_a = page.evaluate("window.liftpath.panelText()")
    stats_a = page.evaluate(CANVAS_STATS)
    t_b = scrub_to(page, 0.75)
    b = page.evaluate("[0, 1].map(k => window.liftpath.drawnBoxes(k))")
    panel_b = page.evaluate("window.liftpath.panelText()")
    stats_b = page.evaluate(CANVAS_STATS)

    duration = plan.duration
    assert t_a == pytest.approx(0.1 * duration, abs=0.02 * duration)
    assert t_b == pytest.approx(0.75 * duration, abs=0.02 * duration)
    for k in range(2):  # each crane's trolley moved by metres
        assert np.abs(np.subtract(a[k][3][:3], b[k][3][:3])).max() > 1.0
    external = re.compile(r"external\s+(-?[\d.]+) m")
    assert external.findall(panel_a) != external.findall(panel_b)
    assert f"t = {t_b:.1f} s" in panel_b and "internal clearance" in panel_b
    assert stats_a["pixels"] != stats_b["pixels"], "the picture did not change"
    assert [u for u in asked if not u.startswith(("file:", "data:", "blob:"))] == []

    png = page.screenshot(path=str(tmp_path / "screenshot.png"))
    atomic_write(SCREENSHOT, png)
    page.close()


BOXES_AT = "(ts) => ts.map(t => [0, 1].map(k => window.liftpath.boxesAt(k, t)))"


def test_the_browser_draws_each_crane_part_where_python_puts_it(browser, page_file, site, plan):
    page, _ = open_viewer(browser, page_file)
    t = plan.cranes[0].t
    js = np.asarray(page.evaluate(BOXES_AT, t.tolist()))
    q = np.stack([c.q for c in plan.cranes], 1)  # (T, n, 3)
    sizes = np.array([site.module(c.module).size for c in plan.cranes], np.float32)
    py = np.asarray(
        jax.vmap(crane_boxes, in_axes=(None, 0, None))(
            crane_params(site.cranes), jnp.asarray(q, jnp.float32), jnp.asarray(sizes)
        )
    )
    assert js.shape == py.shape == (len(t), 2, 7, 7)
    yaw_gap = np.abs((js[..., 6] - py[..., 6] + math.pi) % (2 * math.pi) - math.pi)
    np.testing.assert_allclose(js[..., :6], py[..., :6], atol=2e-3)
    assert yaw_gap.max() < 1e-5
    # between time stamps too: the browser samples the plan as liftpath.liftplan.sample_track does
    mid = 0.5 * (t[:-1] + t[1:])[::7]
    js_mid = np.asarray(page.evaluate(BOXES_AT, mid.tolist()))
    q_mid = np.stack([sample_track(c, mid)[0] for c in plan.cranes], 1)
    py_mid = np.asarray(
        jax.vmap(crane_boxes, in_axes=(None, 0, None))(
            crane_params(site.cranes), jnp.asarray(q_mid, jnp.float32), jnp.asarray(sizes)
        )
    )
    np.testing.assert_allclose(js_mid[..., :6], py_mid[..., :6], atol=2e-3)
    # and what is drawn is that model, at the time shown
    now = page.evaluate("window.liftpath.setTime(123.25)")
    drawn = page.evaluate("[0, 1].map(k => window.liftpath.drawnBoxes(k))")
    model = page.evaluate(f"[0, 1].map(k => window.liftpath.boxesAt(k, {now}))")
    np.testing.assert_allclose(drawn, model, atol=1e-4)
    page.close()


def test_the_panel_turns_red_where_a_clearance_breaks_its_rule(browser, site, tmp_path):
    tc1, tc2 = site.cranes
    # at t = 10 s TC1's hook is down in the core and TC2's hook hangs across TC1's jib
    hook2 = np.array(tc2.base) + 20.0 * np.array(
        [math.cos(1.25 * math.pi), math.sin(1.25 * math.pi)]
    )
    slew1 = math.atan2(*(hook2 - np.array(tc1.base))[::-1])
    q1 = np.array([[slew1, 26.0, 5.0], [slew1, 26.0, tc1.jib_height - 20.0]])
    q2 = np.array([[1.25 * math.pi, 20.0, 3.0], [1.25 * math.pi, 20.0, 7.0]])
    still, t = np.zeros((2, 3)), np.array([0.0, 10.0])
    tracks = tuple(
        CraneTrack(c.id, None, t, q, still, np.zeros(2, bool)) for c, q in ((tc1, q1), (tc2, q2))
    )
    bad = LiftPlan(site=site.name, method="test", dt=10.0, cranes=tracks)
    path = tmp_path / "bad.html"
    atomic_write(path, export_page(site, bad))
    page, _ = open_viewer(browser, path)
    external = page.locator('[data-crane="TC1"] [data-f="external"]')
    internal = page.locator('#internal [data-f="internal"]')
    page.evaluate("window.liftpath.setTime(0)")
    assert external.get_attribute("class") == internal.get_attribute("class") == "value ok"
    page.evaluate("window.liftpath.setTime(10)")
    assert external.get_attribute("class") == internal.get_attribute("class") == "value bad"
    assert external.evaluate("e => getComputedStyle(e).color") == "rgb(198, 40, 40)"
    assert "CORE" in page.evaluate("window.liftpath.panelText()")
    page.close()


def test_the_timeline_marks_each_pick_and_release_and_jumps_to_it(browser, page_file, plan):
    page, _ = open_viewer(browser, page_file)
    marks = page.locator("#events .event")
    expected = sorted(
        ((e.t, f"{c.crane} {e.kind}") for c in plan.cranes for e in c.events), key=lambda x: x[0]
    )
    assert sorted(marks.all_inner_texts()) == sorted(text for _, text in expected)
    t_release, _ = next(x for x in expected if x[1] == "TC2 release")
    page.locator("#events .event", has_text="TC2 release").click()
    assert page.evaluate("window.liftpath.time()") == pytest.approx(t_release)
    assert "module 30330" in page.evaluate("window.liftpath.panelText()")
    page.close()


def test_playing_advances_the_time_and_stops_at_the_end(browser, page_file):
    page, _ = open_viewer(browser, page_file)
    page.evaluate("window.liftpath.setTime(window.liftpath.t1 - 1)")
    page.select_option("#speed", "50")
    page.click("#play")
    page.wait_for_function("!window.liftpath.playing()", timeout=10_000)
    assert page.evaluate("window.liftpath.time()") == page.evaluate("window.liftpath.t1")
    page.close()


SHIELD_STRIP = """() => {
  const strip = document.getElementById('shield-strip');
  const px = strip.getContext('2d').getImageData(0, 0, strip.width, strip.height).data;
  const cols = [];
  for (let x = 0; x < strip.width; x++) {
    const i = 4 * (strip.width + x);  // the second row
    if (px[i + 3] > 0 && px[i] < 40 && px[i + 1] > 140 && px[i + 2] > 160) cols.push(x);
  }
  return {width: strip.width, cols, visible: strip.checkVisibility()};
}"""


def test_the_crane_the_shield_holds_turns_cyan_with_a_badge_and_the_timeline_marks_it(
    browser, shielded_page_file, page_file, shielded_plan
):
    page, _ = open_viewer(browser, shielded_page_file)
    badges = [page.locator(f'[data-crane="{c}"] [data-f="shield"]') for c in ("TC1", "TC2")]
    page.evaluate("window.liftpath.setTime(25)")  # within TC1's shielded steps
    assert page.evaluate("[0, 1].map(k => window.liftpath.shielding(k))") == [True, False]
    assert page.evaluate("[0, 1].map(k => window.liftpath.tinted(k))") == [True, False]
    assert badges[0].is_visible() and not badges[1].is_visible()
    assert "shield" in page.evaluate("window.liftpath.panelText()")
    assert "shield intervenes" in page.locator("#legend").inner_text()
    # each flag ends its step: the first flagged step runs from 19.5 s to 20 s, the last to 29.5 s
    at = "(ts) => ts.map(t => (window.liftpath.setTime(t), window.liftpath.shielding(0)))"
    assert page.evaluate(at, [19.4, 19.6, 29.4, 29.6]) == [False, True, True, False]
    page.evaluate("window.liftpath.setTime(100)")
    assert page.evaluate("[0, 1].map(k => window.liftpath.tinted(k))") == [False, False]
    assert not badges[0].is_visible()
    assert "shield" not in page.evaluate("window.liftpath.panelText()")
    strip = page.evaluate(SHIELD_STRIP)
    t0, t1 = page.evaluate("[window.liftpath.t0, window.liftpath.t1]")
    t = shielded_plan.cranes[0].t
    start, end = ((t[i] - t0) / (t1 - t0) * strip["width"] for i in (39, 59))
    assert strip["visible"] and strip["cols"]
    assert min(strip["cols"]) == pytest.approx(start, abs=2)
    assert max(strip["cols"]) == pytest.approx(end, abs=2)
    page.close()
    plain, _ = open_viewer(browser, page_file)  # without the flags: no badge, strip or tint
    assert plain.locator('[data-f="shield"]').count() == 0
    assert not plain.evaluate(SHIELD_STRIP)["visible"]
    plain.evaluate("window.liftpath.setTime(25)")
    assert plain.evaluate("[0, 1].map(k => window.liftpath.tinted(k))") == [False, False]
    assert "shield" not in plain.locator("#legend").inner_text()
    plain.close()


def test_a_storey_plays_with_each_module_appearing_at_its_set_down(browser, storey, tmp_path):
    site, plan, _ = storey
    path = tmp_path / "storey.html"
    atomic_write(path, export_page(site, plan, "storey"))
    page, _ = open_viewer(browser, path)
    track = plan.track("TC1")
    first, second = track.events[1], track.events[3]  # TC1 sets M07-N00, then M07-N01
    page.evaluate(f"window.liftpath.setTime({first.t - 1.0})")
    assert first.module not in page.evaluate("window.liftpath.placedModules()")
    page.evaluate(f"window.liftpath.setTime({first.t + 1.0})")
    assert first.module in page.evaluate("window.liftpath.placedModules()")
    assert f"module {second.module} (2 of 2)" in page.evaluate("window.liftpath.panelText()")
    page.evaluate(f"window.liftpath.setTime({plan.duration})")
    placed = page.evaluate("window.liftpath.placedModules()")
    assert sorted(placed) == sorted(m for t in plan.cranes for m in lifted_modules(t))
    k = page.evaluate("window.liftpath.cranes").index("TC1")
    drawn = np.array(page.evaluate(f"window.liftpath.drawnBoxes({k})"))
    assert np.isfinite(drawn).all()
    page.close()
