"""The rendered frame source moved into the product (offboard/vision/render_source.py);
this path stays for its callers."""

from offboard.vision.render_source import RenderedFrames  # noqa: F401
