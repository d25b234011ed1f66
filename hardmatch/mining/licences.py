"""Which Commons licences a release may carry, and the attribution line of an image.

A licence is read from the manifest's ``license`` object (``code``, else ``short``), normalised
(``"CC BY-SA 4.0"`` -> ``cc-by-sa-4.0``) and put in a family: ``cc0``, ``pd``, ``cc-by``,
``cc-by-sa``, ``cc-by-nc``/``cc-by-nd``/... (non-commercial or no-derivatives: never allowed),
or ``other:<code>``. The default release allows :data:`PERMISSIVE`; other codes can be allowed
by name.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Iterable

PERMISSIVE: tuple[str, ...] = ("cc0", "pd", "cc-by", "cc-by-sa")
RESTRICTIVE_PARTS = ("nc", "nd")


def normalise_code(licence: Any) -> str:
    """The normalised licence code of a manifest ``license`` object ('' when absent)."""
    if not isinstance(licence, dict):
        return ""
    raw = licence.get("code") or licence.get("short") or ""
    if not isinstance(raw, str):
        return ""
    return re.sub(r"[\s_]+", "-", raw.strip().lower()).strip("-")


def licence_family(code: str) -> str:
    """Family of a normalised code (see the module docstring)."""
    if not code:
        return ""
    if code in ("cc0", "cc-zero") or code.startswith("cc0-") or code.startswith("cc-zero"):
        return "cc0"
    if code == "pd" or code.startswith("pd-") or code.startswith("public-domain"):
        return "pd"
    m = re.match(r"^cc-by((?:-[a-z]+)*?)(?:-\d.*)?$", code)
    if m:
        parts = [p for p in m.group(1).split("-") if p]
        if any(p in RESTRICTIVE_PARTS for p in parts):
            return "cc-by-" + "-".join(parts)
        if parts == ["sa"]:
            return "cc-by-sa"
        if not parts:
            return "cc-by"
    return f"other:{code}"


@dataclass(frozen=True)
class LicenceVerdict:
    ok: bool
    family: str
    reason: str = ""  # why not, when not ok


def check_licence(entry: dict, allowed: Iterable[str] = PERMISSIVE) -> LicenceVerdict:
    """Whether the manifest entry ``entry`` may go into a release: a licence in ``allowed``
    (families or exact normalised codes; ``nc``/``nd`` never) and, where attribution is
    required (``attribution_required`` or any ``cc-by*``), an author or a credit line."""
    allowed = set(allowed)
    lic = entry.get("license")
    code = normalise_code(lic)
    fam = licence_family(code)
    if not code:
        return LicenceVerdict(False, "", "has no licence")
    parts = fam.split("-")[2:] if fam.startswith("cc-by-") else []
    if any(p in RESTRICTIVE_PARTS for p in parts):
        return LicenceVerdict(False, fam, f"licence {lic.get('short') or code!r} is not permissive (non-commercial or no-derivatives)")
    if fam not in allowed and code not in allowed:
        return LicenceVerdict(False, fam, f"licence {lic.get('short') or code!r} is not allowed "
                                          f"(allowed: {', '.join(sorted(allowed))}; add it with --allow-licence {code})")
    needs = bool(lic.get("attribution_required")) or fam.startswith("cc-by")
    if needs and not (_text(entry.get("author")) or _text(entry.get("credit"))):
        return LicenceVerdict(False, fam, f"licence {lic.get('short') or code!r} requires attribution but the entry has no author or credit")
    return LicenceVerdict(True, fam)


def _text(v: Any) -> str:
    return v.strip() if isinstance(v, str) else ""


def attribution_line(entry: dict) -> str:
    """One human-readable line: ``"<title>" by <author>, <licence> (<licence url>), <page url>``."""
    lic = entry.get("license") or {}
    who = _text(entry.get("author")) or _text(entry.get("credit")) or "unknown author"
    title = _text(entry.get("title")).removeprefix("File:")
    lic_s = _text(lic.get("short")) or normalise_code(lic)
    url = _text(lic.get("url"))
    page = _text(entry.get("curid_url")) or _text(entry.get("description_url"))
    return f'"{title}" by {who}, {lic_s}' + (f" ({url})" if url else "") + (f", {page}" if page else "")
