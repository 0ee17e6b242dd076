"""Whether a browser loaded every figure of an HTML page (headless Chromium, `tests.dashboard`)."""

from __future__ import annotations

import re
from pathlib import Path

from tests.dashboard import rendered_dom

PROBE = (
    "<script>window.addEventListener('load',()=>{for(const i of document.images){"
    "i.setAttribute('data-ok',String(i.complete&&i.naturalWidth>0))}})</script></body>"
)


def figures_loaded(page: Path, scratch: Path) -> list[bool]:
    """One flag per <img> of `page`: decoded by Chromium. A copy of the page gets the probe script (the
    report itself carries none)."""
    probed = scratch / f"probe_{page.name}"
    probed.write_text(page.read_text().replace("</body>", PROBE))
    dom = rendered_dom(probed.as_uri(), budget_ms=5000)
    return [v == "true" for v in re.findall(r'data-ok="(true|false)"', dom)]
