"""Vision: camera models, marker detection, and the virtual camera (virtual.py)."""
