"""The photos the embedded dataset is made of: files that scikit-image ships inside its wheel
(no download, no pooch fetch). Every one is public domain or CC0 (see :data:`PHOTOS`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DatasetError


@dataclass(frozen=True)
class Photo:
    """One source photo: the ``skimage.data`` function that loads it, and its provenance."""

    name: str
    loader: str
    credit: str
    licence: str


PHOTOS: tuple[Photo, ...] = (
    Photo("astronaut", "astronaut", "NASA (Eileen Collins), NASA Great Images database", "public domain"),
    Photo("coffee", "coffee", "Rachel Michetti, courtesy of Pikolo Espresso Bar", "CC0"),
    Photo("chelsea", "chelsea", "Stefan van der Walt", "CC0"),
    Photo("rocket", "rocket", "SpaceX (DSCOVR launch on Falcon 9)", "public domain"),
    Photo("camera", "camera", "Lav Varshney", "CC0"),
    Photo("brick", "brick", "CC0Textures (Bricks25)", "CC0"),
    Photo("grass", "grass", "linolafett on DeviantArt (Grass 01)", "CC0"),
    Photo("gravel", "gravel", "CC0Textures (Gravel04)", "CC0"),
    Photo("hubble", "hubble_deep_field", "NASA, Hubble eXtreme Deep Field (HubbleSite)", "public domain"),
)

STEREO_CREDIT = (
    "Middlebury 2014 stereo dataset, scene Motorcycle (Scharstein et al., GCPR 2014), as shipped "
    "with scikit-image (down-sampled 4x, with its ground-truth disparity)"
)


def _skimage_data():
    try:
        import skimage.data as data
    except ImportError as e:  # pragma: no cover - scikit-image is a hard dependency
        raise DatasetError(f"the embedded dataset needs scikit-image ({e})") from None
    return data


def load_photos() -> dict[str, np.ndarray]:
    """Name -> (H, W, 3) float32 RGB in [0, 1] for every photo of :data:`PHOTOS`."""
    data = _skimage_data()
    out = {}
    for p in PHOTOS:
        try:
            img = getattr(data, p.loader)()
        except Exception as e:  # a fetch attempt (data not in the wheel) or a missing loader
            raise DatasetError(
                f"scikit-image does not provide the bundled photo {p.loader!r} offline ({e}); "
                "the embedded dataset needs scikit-image >= 0.22 with its bundled data"
            ) from None
        img = np.asarray(img)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        out[p.name] = (img[:, :, :3].astype(np.float32) / 255.0)
    return out


def load_stereo() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Middlebury 2014 Motorcycle pair: left, right (H, W, 3) uint8 and the left image's
    disparity (H, W) float32 in pixels (``x_right = x_left - d``; non-finite: no GT)."""
    data = _skimage_data()
    try:
        left, right, disp = data.stereo_motorcycle()
    except Exception as e:
        raise DatasetError(
            f"scikit-image does not provide the bundled stereo pair 'stereo_motorcycle' offline ({e})"
        ) from None
    return np.asarray(left), np.asarray(right), np.asarray(disp, dtype=np.float32)


def derived_textures(photos: dict[str, np.ndarray], seed: int = 7) -> dict[str, np.ndarray]:
    """Variants for appearance changes with unchanged geometry: snow-covered ground (seasonal),
    a red-tinted brick and a smooth green field (the aerial ground)."""
    import cv2

    rng = np.random.default_rng(seed)
    out = {}
    for name in ("grass", "gravel"):
        tex = photos[name]
        h, w = tex.shape[:2]
        noise = cv2.GaussianBlur(rng.random((h, w), dtype=np.float32), (0, 0), 6)
        noise = (noise - noise.min()) / (np.ptp(noise) + 1e-6)
        cover = np.clip((noise - 0.25) * 3.0, 0.0, 1.0)[:, :, None]
        snow = np.array([0.93, 0.95, 1.0], dtype=np.float32)
        out[f"{name}_snow"] = (cover * snow + (1 - cover) * 0.6 * tex).astype(np.float32)
    out["brick_red"] = np.clip(photos["brick"] * np.array([1.25, 0.75, 0.6], np.float32), 0, 1)
    # fields seen from the air: smoother and greener than the close-up grass photo
    soft = cv2.GaussianBlur(photos["grass"], (0, 0), 2.5)
    out["grass_field"] = np.clip(soft * np.array([0.75, 1.05, 0.55], np.float32), 0, 1)
    return out
