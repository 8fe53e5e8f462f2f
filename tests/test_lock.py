"""The locks in requirements/ agree with pyproject.toml: every declared dependency (runtime and every extra) is
pinned in the dev lock at a version its range allows, and the demo lock pins the same versions as the dev
lock. A dependency added to pyproject.toml without `make lock` fails here, not on a fresh machine."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

if sys.version_info >= (3, 11):
    import tomllib
else:  # the dev extra installs tomli there
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def pins(lock: Path) -> dict[str, str]:
    """name → version of the pins that apply to this interpreter (universal locks carry markers)."""
    out = {}
    env = default_environment()
    for line in lock.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-\[\]]+)==([^\s;\\]+)\s*(?:;\s*([^\\]+))?", line)
        if not m:
            continue
        name, version, marker = m.groups()
        if marker and not Requirement(f"x; {marker.strip()}").marker.evaluate(env):  # type: ignore[union-attr]
            continue
        out[canonicalize_name(name.split("[")[0])] = version
    return out


def declared() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    reqs = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        reqs += extra
    return [Requirement(r) for r in reqs]


def test_every_declared_dependency_is_pinned_within_its_range():
    dev = pins(ROOT / "requirements" / "dev.txt")
    env = default_environment()
    for req in declared():
        if req.marker is not None and not req.marker.evaluate(env):
            continue
        name = canonicalize_name(req.name)
        assert name in dev, f"{req} is not in requirements/dev.txt: run `make lock`"
        assert req.specifier.contains(dev[name], prereleases=True), f"{req} but the lock pins {dev[name]}"


def test_demo_lock_is_the_dev_lock_restricted():
    dev, demo = pins(ROOT / "requirements" / "dev.txt"), pins(ROOT / "requirements" / "demo.txt")
    assert demo, "requirements/demo.txt holds no pins"
    assert {n: v for n, v in demo.items() if dev.get(n) != v} == {}
    assert "maturin" in demo  # the build backend is pinned too


@pytest.mark.parametrize("lock", ["demo.txt", "dev.txt"])
def test_every_pin_has_hashes(lock):
    text = (ROOT / "requirements" / lock).read_text(encoding="utf-8")
    entries = re.split(r"\n(?=[A-Za-z0-9])", text.split("\n", 2)[-1])
    unhashed = [e.split()[0] for e in entries if "==" in e and "--hash=sha256:" not in e]
    assert unhashed == []
