"""The renderer moved into the product (offboard/vision/render.py: `offboard fly --camera
images` renders from an external SITL's ground truth); this path stays for its callers."""

from offboard.vision.render import *  # noqa: F401,F403
from offboard.vision.render import (PlaneTexture, RenderOptions, Renderer, pad_texture,  # noqa: F401
                                    target_points_ned, target_renderer)
