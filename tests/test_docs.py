"""The docs site: `make docs` builds it, and its pages work in a real browser.

The build runs once for this file (`make docs`, warnings as errors). Headless Chromium
(Debian's `chromium` package) then opens the leaderboard page and an env card: the page
renders with its title, every image loads, every internal link points to a file of the
build (and to an id in it, for links with a fragment), and a screenshot is written to
the test's folder and to docs/_build/screenshots/.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
HTML = ROOT / "docs" / "_build" / "html"
SCREENSHOTS = ROOT / "docs" / "_build" / "screenshots"
STAMP = ".venv/.installed"  # make -o: never (re)install; build with this interpreter
PROBE = """<script>
window.addEventListener("load", () => {
  const images = [...document.images].map(i => ({src: i.src, width: i.naturalWidth,
                                                  complete: i.complete}));
  const links = [...document.querySelectorAll("a[href]")].map(a => a.href);
  const out = document.createElement("pre");
  out.id = "probe-result";
  out.textContent = JSON.stringify({title: document.title, images, links});
  document.body.appendChild(out);
});
</script>"""
PAGES = {
    "leaderboard.html": "Leaderboard",
    "envs/halfcar-v0.html": "HalfCar-v0",
}


def chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        if path := shutil.which(name):
            return path
    pytest.skip("headless Chromium is not installed: Debian's package `chromium`")


@pytest.fixture(scope="module")
def built_docs() -> Path:
    pytest.importorskip("sphinx", reason="the docs extra (pip install -e '.[docs]')")
    command = ["make", "-C", str(ROOT), "-o", STAMP, "docs", f"PY={sys.executable}"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"make docs failed:\n{result.stdout}\n{result.stderr}"
    return HTML


def browse(page: Path, *flags: str) -> str:
    with tempfile.TemporaryDirectory() as profile:  # not the user's Chromium profile
        argv = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                f"--user-data-dir={profile}", "--virtual-time-budget=10000", *flags,
                page.as_uri()]  # fmt: skip
        result = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


def probe(page: Path) -> dict:
    """The page's title, images and links as Chromium sees them once it has loaded."""
    copy = page.with_name(f"_probe_{page.name}")  # beside it: the same relative links
    copy.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    try:
        dom = browse(copy, "--dump-dom")
    finally:
        copy.unlink()
    (found,) = re.findall(r'<pre id="probe-result">(.*?)</pre>', dom, flags=re.DOTALL)
    data = json.loads(found.replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"))
    data["links"] = [link.replace(f"_probe_{page.name}", page.name) for link in data["links"]]
    return data


def broken_links(links: list[str], html: Path) -> list[str]:
    """The links into the build that name no file of it, or no id in that file."""
    broken = []
    for link in links:
        url = urlparse(link)
        if url.scheme != "file":
            continue
        target = Path(unquote(url.path))
        missing = not target.is_relative_to(html) or not target.is_file()
        if missing or (url.fragment and f'id="{url.fragment}"' not in target.read_text()):
            broken.append(link)
    return broken


def test_every_env_id_has_a_card_and_the_leaderboard_a_page(built_docs: Path) -> None:
    import gymnasium as gym

    import gym_suspension  # noqa: F401

    ids = [i for i in gym.registry if i.startswith("gym_suspension/")]
    for env_id in ids:
        name = env_id.split("/", 1)[1].lower()
        assert (built_docs / "envs" / f"{name}.html").is_file(), env_id
    index = (built_docs / "envs" / "index.html").read_text()
    assert all(env_id in index for env_id in ids)
    board = (built_docs / "leaderboard.html").read_text()
    assert "quarter-state" in board and "IQM" in board


@pytest.mark.parametrize("page", sorted(PAGES))
def test_page_renders_in_chromium(page: str, built_docs: Path, tmp_path: Path) -> None:
    path = built_docs / page
    seen = probe(path)
    assert seen["title"].startswith(PAGES[page]), seen["title"]
    assert seen["images"], "the page shows no image"
    for image in seen["images"]:
        assert image["complete"] and image["width"] > 0, f"image did not load: {image['src']}"
    assert not broken_links(seen["links"], built_docs)
    shot = tmp_path / (page.replace("/", "_").replace(".html", ".png"))
    browse(path, f"--screenshot={shot}", "--window-size=1280,1600")
    assert shot.stat().st_size > 10_000
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shutil.copy(shot, SCREENSHOTS / shot.name)
