"""Versions and hardware, recorded in every result. Reads package metadata; imports nothing heavy."""
from __future__ import annotations

import os
import platform
import sys
from importlib import metadata


def _dist_version(*names: str) -> str | None:
    for n in names:
        try:
            return metadata.version(n)
        except metadata.PackageNotFoundError:
            continue
    return None


def versions() -> dict[str, str | None]:
    import cv2
    import numpy as np

    from . import __version__

    return {
        "hardmatch": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "torch": _dist_version("torch"),
    }


def hardware(device: str | None = None) -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    gpu = None
    if device and device.startswith("cuda") and "torch" in sys.modules:
        torch = sys.modules["torch"]
        try:
            gpu = torch.cuda.get_device_name(0)
        except Exception:  # noqa: BLE001 - informative only
            gpu = None
    return {"cpu": cpu, "cores": os.cpu_count(), "gpu": gpu, "device": device or "cpu",
            "platform": platform.platform()}
