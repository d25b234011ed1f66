"""Fixtures of the scraper tests: a fake Commons server on 127.0.0.1 and the CLI arguments."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # fakewiki, world

from fakewiki import FakeCommons  # noqa: E402
from world import make_world, write_categories  # noqa: E402

CONTACT = "hardmatch-tests@example.org"


@pytest.fixture
def world():
    return make_world()


@pytest.fixture
def fake(world):
    with FakeCommons(world) as fc:
        yield fc


@pytest.fixture
def cats_toml(tmp_path: Path) -> Path:
    return write_categories(tmp_path / "categories.toml")


def scrape_args(fake: FakeCommons, cats: Path, out: Path, *extra: str) -> list[str]:
    """The command line of a test scrape (small thumbnails so that it runs in seconds)."""
    return ["scrape", "--categories", str(cats), "--contact", CONTACT, "--api", fake.api_url,
            "--out", str(out), "--thumb-width", "330", "--min-width", "200", "--min-height", "200", *extra]


class FakeSleep:
    """Records the waits a client asks for instead of waiting."""

    def __init__(self) -> None:
        self.calls: list[float] = []

    def __call__(self, s: float) -> None:
        self.calls.append(s)


@pytest.fixture
def fake_sleep() -> FakeSleep:
    return FakeSleep()
