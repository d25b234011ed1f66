"""Fixtures of the annotator tests: the X session for GUI tests (skips without Xvfb/xdotool or a GUI cv2)."""
from .annotator_gui import xsession  # noqa: F401  (a fixture)
