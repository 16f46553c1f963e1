"""The web viewer in headless Debian Chromium (Playwright, never a downloaded browser).

The list page loads, a submitted episode appears, its page receives live updates (the step counter
advances), the replay slider changes the shown step, and screenshots are written as test artifacts
(and to docs/img/ when GEONAV_WRITE_DOCS_IMG=1).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.browser, pytest.mark.slow]

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
DOCS_IMG = Path(__file__).resolve().parents[2] / "docs" / "img"
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian chromium is not installed (make test installs it when it can run apt-get as root)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


def shot(page, name: str) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)
    if os.environ.get("GEONAV_WRITE_DOCS_IMG") == "1":
        page.screenshot(path=str(DOCS_IMG / f"{name}.png"), full_page=True)


def test_list_submit_live_and_replay(stack, browser):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{stack.url}/")
    page.wait_for_selector("#map option", state="attached", timeout=30_000)
    page.wait_for_selector("#episode option", state="attached", timeout=30_000)
    page.click("#submit")
    page.wait_for_url("**/view/ep-*", timeout=30_000)
    episode_id = page.url.rsplit("/", 1)[1]

    # live: the step counter advances while the episode runs
    page.wait_for_function("Number(document.getElementById('step').textContent) >= 2", timeout=120_000)
    first = int(page.text_content("#step"))
    page.wait_for_function(f"Number(document.getElementById('step').textContent) > {first}", timeout=120_000)
    shot(page, "viewer_episode")

    # replay once finished
    page.wait_for_selector("#replay-card:not([hidden])", timeout=600_000)
    slider_max = int(page.get_attribute("#replay", "max"))
    assert slider_max >= 2
    page.eval_on_selector(
        "#replay", "(el) => { el.value = '2'; el.dispatchEvent(new Event('input', { bubbles: true })); }"
    )
    assert page.text_content("#replay-step") == "2"
    assert page.text_content("#step") == "2"
    assert page.text_content("#status") == "finished"
    shot(page, "viewer_replay")

    # the list shows the episode
    page.goto(f"{stack.url}/")
    page.wait_for_selector(f"tr[data-id='{episode_id}']", timeout=30_000)
    shot(page, "viewer_list")
    assert not errors, errors


def test_token_is_asked_for_and_kept_in_session_storage(stack, browser):
    page = browser.new_page()
    page.goto(f"{stack.url}/")
    page.fill("#token", "some-token")
    with page.expect_navigation():  # the page reloads with the token
        page.dispatch_event("#token", "change")
    assert page.evaluate("sessionStorage.getItem('geonav-token')") == "some-token"
    assert page.input_value("#token") == "some-token"
