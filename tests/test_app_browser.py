"""The app in a real browser: Debian's Chromium driven by Playwright, against a live local server."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

import synthesis_doubles as doubles
from app_server import running_app
from conf_sections import app_settings
from walkvae.motion.bvh import read_bvh

CHROMIUM = os.environ.get("WALKVAE_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="module")
def server_url():
    with running_app(app_settings()) as port:
        yield f"http://127.0.0.1:{port}"


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} not found: install Debian's chromium package (listed in .ci/apt-packages)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


def drag_slider(page, selector: str, fraction: float) -> None:
    box = page.locator(selector).bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + box["width"] / 2, y)
    page.mouse.down()
    for k in range(1, 6):
        page.mouse.move(box["x"] + box["width"] * (0.5 + (fraction - 0.5) * k / 5), y)
    page.mouse.up()


def test_sliders_add_frames_and_bvh_download(server_url, browser, tmp_path):
    page = browser.new_page(viewport={"width": 1280, "height": 760}, accept_downloads=True)
    errors = []
    page.on("pageerror", lambda err: errors.append(str(err)))
    page.goto(server_url + "/")
    page.wait_for_function("() => window.walkvae && window.walkvae.ready", timeout=20000)
    assert page.locator("#timeline").get_attribute("data-frames") == "61"

    page.click("#play")  # pause, so only a slider can change the drawn pose
    page.wait_for_function("() => !window.walkvae.playing")
    page.wait_for_timeout(100)
    before = page.evaluate("window.walkvae.drawnChecksum")
    pixels_before = page.locator("#scene").screenshot()
    drag_slider(page, "#slider-0", 0.9)
    page.wait_for_function("() => window.walkvae.latencies.length > 0 && !window.walkvae.busy")
    assert page.evaluate("window.walkvae.drawnChecksum") != before
    assert page.locator("#scene").screenshot() != pixels_before
    assert float(page.locator("#slider-0").input_value()) > 1.0
    # the latent panel follows the main sliders
    page.click("#latent-panel summary")
    assert abs(float(page.locator("#latent-0").input_value())) > 0.5

    page.click("#add")
    page.click("#add")
    page.wait_for_function("() => document.getElementById('timeline').dataset.frames === '181'", timeout=20000)
    assert "3 clips" in page.locator("#timeline").inner_text()

    page.click("#play")
    page.wait_for_timeout(700)
    with page.expect_download() as info:
        page.click("#download")
    path = tmp_path / "walk.bvh"
    info.value.save_as(path)
    motion = read_bvh(path)
    assert motion.num_frames == 181 and motion.skeleton.num_joints == 21

    shot = tmp_path / "app.png"
    page.screenshot(path=str(shot))
    if os.environ.get("WALKVAE_SCREENSHOT"):
        shutil.copy(shot, os.environ["WALKVAE_SCREENSHOT"])
    assert shot.stat().st_size > 10000
    assert not errors, errors
    assert page.evaluate("window.walkvae.errors") == 0
    page.close()


def test_the_stride_phase_is_one_dial_and_calibrated_sliders_read_in_their_units(browser):
    with running_app(app_settings(), doubles.make_synthesizer(phase_radius=1.3, calibrated=True)) as port:
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        errors = []
        page.on("pageerror", lambda err: errors.append(str(err)))
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function("() => window.walkvae && window.walkvae.ready", timeout=20000)
        assert page.locator("#slider-3").count() == 0 and page.locator("#slider-4").count() == 0
        assert page.locator("#phase-dial").count() == 1
        first = page.evaluate("window.walkvae.clips[0].spec.sliders")
        assert first[3] == pytest.approx(1.3) and first[4] == pytest.approx(0.0)  # the dial at 0°, not the origin
        page.click("#play")
        page.wait_for_function("() => !window.walkvae.playing")
        drag_slider(page, "#phase-dial", 0.75)  # about 270°
        page.wait_for_function("() => window.walkvae.latencies.length > 0 && !window.walkvae.busy")
        cos, sin = page.evaluate("window.walkvae.clips[0].spec.sliders")[3:]
        assert (cos**2 + sin**2) ** 0.5 == pytest.approx(1.3, abs=1e-6) and sin < -1.0
        assert 180 < float(page.locator("#phase-dial").input_value()) < 360
        shown = lambda i: page.locator(f"#slider-{i} + output").inner_text()  # noqa: E731
        assert (shown(0), shown(1), shown(2)) == ("60.0 cm", "60.0 cm", "0.0 deg/s")
        drag_slider(page, "#slider-2", 0.9)
        page.wait_for_function("() => !window.walkvae.busy")
        value = float(page.locator("#slider-2").input_value())
        assert value > 1.0 and shown(2) == f"{20.0 * value:.1f} deg/s"
        assert not errors, errors
        page.close()
