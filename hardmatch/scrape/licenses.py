"""The licence policy: which Commons files a redistributed dataset may keep, and why not.

Tiers: ``pd`` (public domain, PD mark), ``cc0``, ``by`` (CC BY, any version or port),
``by-sa`` (share-alike; kept only when asked). NC, ND, unknown licences, non-free files and files
tagged for deletion are rejected; the reason is always kept. The decision reads the normalised
``License`` code first, then ``LicenseShortName``/``UsageTerms``, then ``LicenseUrl`` (CC0 and
PD files usually have no URL, so none is required).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Literal, Mapping

from .extmeta import field, html_to_text

Tier = Literal["pd", "cc0", "by", "by-sa"]
TIERS: tuple[str, ...] = ("pd", "cc0", "by", "by-sa")
DEFAULT_TIERS: frozenset[str] = frozenset({"pd", "cc0", "by"})


@dataclass(frozen=True)
class LicenseDecision:
    """``tier`` is None for an unrecognised licence; ``reason`` is '' when accepted."""

    tier: str | None
    accepted: bool
    reason: str


_NC = re.compile(r"(\bnc\b|non[- ]?commercial|-nc-|-nc$|/by-nc)", re.I)
_ND = re.compile(r"(\bnd\b|no[- ]?deriv|-nd-|-nd$|/by-nd|/by-nc-nd)", re.I)
_CODE_TIERS: tuple[tuple[re.Pattern, str], ...] = (
    (re.compile(r"^(pd|cc-pd|pdm|pdm-1\.0|public[- ]domain)$"), "pd"),
    (re.compile(r"^cc0(-1\.0)?$"), "cc0"),
    (re.compile(r"^cc-by-sa-\d"), "by-sa"),
    (re.compile(r"^cc-sa-\d"), "by-sa"),
    (re.compile(r"^cc-by-\d"), "by"),
)
_TEXT_TIERS: tuple[tuple[re.Pattern, str], ...] = (
    (re.compile(r"^(public domain|pd\b|cc[- ]pd\b|public domain mark)", re.I), "pd"),
    (re.compile(r"^cc0\b|^cc[- ]zero\b|^creative commons zero", re.I), "cc0"),
    (re.compile(r"^cc[- ]by[- ]sa\b|^creative commons attribution[- ]share ?alike", re.I), "by-sa"),
    (re.compile(r"^cc[- ]sa\b", re.I), "by-sa"),
    (re.compile(r"^cc[- ]by\b|^creative commons attribution\b", re.I), "by"),
)
_URL_TIERS: tuple[tuple[re.Pattern, str], ...] = (
    (re.compile(r"creativecommons\.org/publicdomain/zero/", re.I), "cc0"),
    (re.compile(r"creativecommons\.org/publicdomain/mark/", re.I), "pd"),
    (re.compile(r"creativecommons\.org/licenses/by-sa/", re.I), "by-sa"),
    (re.compile(r"creativecommons\.org/licenses/by/", re.I), "by"),
)


def license_tier(ext: Mapping[str, Any]) -> str | None:
    """The tier of a file's licence, or None when it is not one we recognise (NC/ND -> None)."""
    code = field(ext, "License").strip().lower()
    short = html_to_text(field(ext, "LicenseShortName"))
    terms = html_to_text(field(ext, "UsageTerms"))
    url = field(ext, "LicenseUrl").strip()
    if any(_NC.search(s) or _ND.search(s) for s in (code, short, url) if s):
        return None
    for rx, tier in _CODE_TIERS:
        if code and rx.search(code):
            return tier
    for text in (short, terms):
        for rx, tier in _TEXT_TIERS:
            if text and rx.search(text):
                return tier
    for rx, tier in _URL_TIERS:
        if url and rx.search(url):
            return tier
    return None


def decide(ext: Mapping[str, Any], allowed: frozenset[str] = DEFAULT_TIERS) -> LicenseDecision:
    """Apply the policy to one file's extmetadata. ``allowed`` is a subset of :data:`TIERS`."""
    deletion = html_to_text(field(ext, "DeletionReason"))
    if deletion:
        return LicenseDecision(None, False, f"tagged for deletion: {deletion[:120]}")
    if field(ext, "NonFree").strip().lower() not in ("", "false", "0"):
        return LicenseDecision(None, False, "marked non-free")
    short = html_to_text(field(ext, "LicenseShortName")) or field(ext, "License") or "(none)"
    code = field(ext, "License").strip().lower()
    url = field(ext, "LicenseUrl").strip()
    for s in (code, short, url):
        if s and _NC.search(s):
            return LicenseDecision(None, False, f"non-commercial licence: {short}")
        if s and _ND.search(s):
            return LicenseDecision(None, False, f"no-derivatives licence: {short}")
    tier = license_tier(ext)
    if tier is None:
        return LicenseDecision(None, False, f"unknown licence: {short}")
    if tier not in allowed:
        hint = " (pass --allow-share-alike to keep it)" if tier == "by-sa" else ""
        return LicenseDecision(tier, False, f"licence tier {tier} not allowed: {short}{hint}")
    return LicenseDecision(tier, True, "")
