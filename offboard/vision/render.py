"""Rendered camera images: what the simulated camera sees of the pad and the ground.

The ground is a plane at NED down = ground_d_m carrying a texture (gray, `res_m` per texel,
row 0 at the north edge, column 0 at the west edge). A frame is rendered exactly through the
camera model (offboard.vision.camera): every pixel's undistorted normalised coordinates are
computed once per camera; per frame they go through one homography (camera pose -> ground
plane -> texture texel) and cv2.remap samples the texture. Distortion, mount and offset are
the camera model's, so the image agrees with `CameraModel.project_body` to numerical noise.

Options (RenderOptions): Gaussian blur (px), sensor noise (gray levels, seeded), exposure
gain, motion blur along the image motion of the body rates during `exposure_s`.
The pad: a white square with the target's markers (printed face up, top edge north, the
convention of offboard.vision.detect), optional extra markers with other ids (distractors).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from offboard.frames import quat_to_rot
from offboard.vision.camera import CameraModel
from offboard.vision.detect import CORNER_NE, MarkerTarget, dictionary_by_name


@dataclass(frozen=True)
class RenderOptions:
    """blur_px: Gaussian blur sigma (px). noise_gray: sensor noise 1 sigma (gray levels of
    255). exposure: gain on the radiance (1 = nominal; >1 over-exposed, clipped).
    exposure_s: shutter time for motion blur (s; 0: none). seed: noise seed."""

    blur_px: float = 0.0
    noise_gray: float = 0.0
    exposure: float = 1.0
    exposure_s: float = 0.0
    seed: int = 0


@dataclass
class PlaneTexture:
    """A gray texture on the ground plane: image[row, col], res_m per texel; (n0_m, e0_m) is
    the north-west corner (the outer edge of texel (0, 0))."""

    image: np.ndarray
    res_m: float
    n0_m: float
    e0_m: float

    def ne_to_texel(self) -> np.ndarray:
        """3x3: homogeneous (N, E, 1) -> (col, row, 1), texel centres at integer + 0."""
        r = self.res_m
        return np.array([[0.0, 1.0 / r, -self.e0_m / r - 0.5],
                         [-1.0 / r, 0.0, self.n0_m / r - 0.5],
                         [0.0, 0.0, 1.0]])


@functools.lru_cache(maxsize=4)
def ground_texture(half_size_m: float = 8.0, res_m: float = 0.005, seed: int = 0, lo: int = 70, hi: int = 150) -> np.ndarray:
    """Smooth random gray ground (grass/gravel-like blobs, no straight edges), square.
    Cached and read-only: copy before drawing on it."""
    n = int(round(2 * half_size_m / res_m))
    rng = np.random.default_rng(seed)
    coarse = cv2.resize(rng.random((64, 64), dtype=np.float32), (n, n), interpolation=cv2.INTER_CUBIC)
    mid = cv2.resize(rng.random((512, 512), dtype=np.float32), (n, n), interpolation=cv2.INTER_LINEAR)
    # lo + (hi - lo) * ((0.65 coarse + 0.35 mid - min) / (max - min)), in place in float32:
    # at the default size each temporary would be another n x n float32 image (tens of MB)
    t = np.multiply(coarse, 0.65, out=coarse)
    t += np.multiply(mid, 0.35, out=mid)
    t_min = t.min()
    span = max(1e-6, float(t.max() - t_min))
    t -= t_min
    t /= span
    t *= hi - lo
    t += lo
    img = t.astype(np.uint8)
    img.flags.writeable = False
    return img


def pad_texture(target: MarkerTarget, pad_half_m: float | None = None, res_m: float = 0.005,
                ground_half_m: float = 8.0, extra_markers: tuple = (), seed: int = 0) -> PlaneTexture:
    """The ground with the pad: a white square (default: 0.15 m of white around the markers)
    carrying the target's markers at their positions (NED offsets about the target centre;
    the texture is centred on it). extra_markers: ((id, n_m, e_m, size_m), ...) distractors."""
    img = ground_texture(ground_half_m, res_m, seed).copy()
    tex = PlaneTexture(img, res_m, ground_half_m, -ground_half_m)
    corners = target.marker_corners_ne()
    if pad_half_m is None:
        pad_half_m = max(float(np.abs(c).max()) for c in corners.values()) + 0.15
    _fill_square(tex, 0.0, 0.0, pad_half_m, 255)
    d = dictionary_by_name(target.dictionary)
    for mid, cs in corners.items():
        centre = cs.mean(axis=0)
        _draw_marker(tex, d, mid, centre[0], centre[1], target.size_of(mid))
    for mid, n, e, size in extra_markers:
        _fill_square(tex, n, e, size * 0.75, 255)
        _draw_marker(tex, d, int(mid), n, e, size)
    return tex


def _texel(tex: PlaneTexture, n: float, e: float) -> tuple[int, int]:
    """(col, row) of the texel boundary nearest to (n, e)."""
    return int(round((e - tex.e0_m) / tex.res_m)), int(round((tex.n0_m - n) / tex.res_m))


def _fill_square(tex: PlaneTexture, n: float, e: float, half_m: float, value: int) -> None:
    c0, r0 = _texel(tex, n + half_m, e - half_m)
    c1, r1 = _texel(tex, n - half_m, e + half_m)
    tex.image[max(0, r0):max(0, r1), max(0, c0):max(0, c1)] = value


def _draw_marker(tex: PlaneTexture, dictionary, mid: int, n: float, e: float, size_m: float) -> None:
    """The marker's black square with its top-left corner at (n + s/2, e - s/2); the corner
    must fall on a texel boundary for the image to be exact (checked)."""
    side = size_m / tex.res_m
    if abs(side - round(side)) > 1e-6:
        raise ValueError(f"marker size {size_m} m is not a whole number of {tex.res_m} m texels")
    c0, r0 = _texel(tex, n + size_m / 2, e - size_m / 2)
    for got, want in ((c0, (e - size_m / 2 - tex.e0_m) / tex.res_m), (r0, (tex.n0_m - n - size_m / 2) / tex.res_m)):
        if abs(got - want) > 1e-6:
            raise ValueError(f"marker {mid} corner is not on a texel boundary: choose positions in multiples of {tex.res_m} m")
    side = int(round(side))
    m = cv2.aruco.generateImageMarker(dictionary, int(mid), side, borderBits=1)
    tex.image[r0:r0 + side, c0:c0 + side] = m


class Renderer:
    """Renders gray frames of a textured ground plane through a camera model."""

    def __init__(self, camera: CameraModel, texture: PlaneTexture, ground_d_m: float = 0.0,
                 target_ned_m=(0.0, 0.0, 0.0), options: RenderOptions = RenderOptions(), sky_gray: int = 200):
        self.camera = camera
        self.texture = texture
        self.ground_d_m = float(ground_d_m)
        self.target_ned_m = tuple(float(c) for c in target_ned_m)
        self.options = options
        self.sky_gray = int(sky_gray)
        self._rng = np.random.default_rng(options.seed)
        w, h = camera.width_px, camera.height_px
        self._grid: tuple[np.ndarray, np.ndarray] | None = None   # see _pixel_grid
        self._A = texture.ne_to_texel() @ np.array([[1.0, 0, -self.target_ned_m[0]], [0, 1.0, -self.target_ned_m[1]], [0, 0, 1.0]])
        # what render() needs of the camera on every frame, computed once per camera
        self._R_bc = camera.R_body_cam
        self._offset = np.asarray(camera.offset_frd_m, dtype=float)
        self._undistorted = not camera.dist_coeffs.any()
        self._K_inv = np.linalg.inv(camera.camera_matrix)
        self._corners_h = np.array([[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], dtype=float)

    def _pixel_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Every pixel's undistorted normalised x and y (float32, HxW each): computed on the
        first frame that needs them (one with distortion or the horizon in view; an ideal
        camera above the ground never does), then kept."""
        if self._grid is None:
            cam = self.camera
            try:   # shared by the renderers of one lens: undistorting every pixel is slow
                lens = (cam.width_px, cam.height_px, cam.K, cam.dist, cam.model)
                self._grid = _lens_grid(repr(lens), lens)   # repr: -0.0 and 0.0 are not the same lens here
            except TypeError:   # an unhashable K or dist (lists)
                self._grid = _pixel_grid(cam)
        return self._grid

    def camera_pose(self, pos_ned_m, q_wxyz) -> tuple[np.ndarray, np.ndarray]:
        """(optical centre NED, camera -> NED rotation 3x3) for a body pose."""
        R_nb = np.array(quat_to_rot(tuple(q_wxyz)), dtype=float).reshape(3, 3)
        C = np.asarray(pos_ned_m, dtype=float) + R_nb @ self._offset
        return C, R_nb @ self._R_bc

    def texel_homography(self, pos_ned_m, q_wxyz) -> np.ndarray:
        """3x3: undistorted normalised image coordinates (x, y, 1) -> texture (col, row, 1)."""
        return self._texel_homography(*self.camera_pose(pos_ned_m, q_wxyz))

    def _texel_homography(self, C: np.ndarray, M: np.ndarray) -> np.ndarray:
        h = self.ground_d_m - C[2]
        H_ne = np.stack([C[0] * M[2] + h * M[0], C[1] * M[2] + h * M[1], M[2]])
        return self._A @ H_ne

    def render(self, pos_ned_m, q_wxyz, rate_frd_rad_s=(0.0, 0.0, 0.0)) -> np.ndarray:
        """A gray uint8 frame (height x width) seen from body pose (NED m, q FRD->NED)."""
        C, M_nc = self.camera_pose(pos_ned_m, q_wxyz)
        cam = self.camera
        above = self.ground_d_m > C[2]
        if not above:
            # the camera at or below the ground plane: no ray meets it, the whole frame is
            # sky (nothing to sample)
            tex = self.texture.image
            img = np.full((cam.height_px, cam.width_px) + tex.shape[2:], self.sky_gray, dtype=tex.dtype)
            return self._finish(img, rate_frd_rad_s)
        H = self._texel_homography(C, M_nc)
        if self._undistorted:
            # undistorted: one projective warp, pixel -> texel, when every ray meets the
            # ground (w is linear in x, y: its sign over the image is that of the corners)
            M = H @ self._K_inv
            c = self._corners_h @ M[2]
            if np.all(c > 1e-6):
                img = cv2.warpPerspective(self.texture.image, M, (cam.width_px, cam.height_px),
                                          flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT_101)
                return self._finish(img, rate_frd_rad_s)
        H = H.astype(np.float32)
        x, y = self._pixel_grid()
        wz = H[2, 0] * x + H[2, 1] * y + H[2, 2]
        up = wz <= 1e-6
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / wz
            mx = (H[0, 0] * x + H[0, 1] * y + H[0, 2]) * inv
            my = (H[1, 0] * x + H[1, 1] * y + H[1, 2]) * inv
        if up.any():
            mx[up] = -1e6
            my[up] = -1e6
        img = cv2.remap(self.texture.image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
        if up.any():
            img[up] = self.sky_gray
        return self._finish(img, rate_frd_rad_s)

    def _finish(self, img: np.ndarray, rate_frd_rad_s) -> np.ndarray:
        o = self.options
        if o.exposure_s > 0.0:
            w_cam = self.camera.R_body_cam.T @ np.asarray(rate_frd_rad_s, dtype=float)
            f = float(self.camera.camera_matrix[0, 0])
            dx, dy = f * w_cam[1] * o.exposure_s, -f * w_cam[0] * o.exposure_s
            length = math.hypot(dx, dy)
            if length > 0.5:
                img = cv2.filter2D(img, -1, _line_kernel(dx, dy))
        if o.blur_px > 0.0:
            img = cv2.GaussianBlur(img, (0, 0), o.blur_px)
        if o.exposure != 1.0:
            img = cv2.convertScaleAbs(img, alpha=o.exposure)  # saturating gain
        if o.noise_gray > 0.0:
            img = self._add_noise(img)
        return img

    _BANK, _PAD = 6, 37

    def _add_noise(self, img: np.ndarray) -> np.ndarray:
        """Gaussian sensor noise (sigma noise_gray), saturating: a seeded bank of noise fields
        drawn once, a random one at a random offset per frame (C-speed per frame)."""
        h, w = img.shape
        if getattr(self, "_noise_bank", None) is None:
            # the bank is a function of the generator's state, the frame size and sigma: a
            # renderer starting from a state seen before (the same seed: every flight of a test
            # module) takes the bank drawn then and the generator's state after those draws,
            # so every later draw is the same too (drawing a bank is slow)
            st = self._rng.bit_generator.state
            if st.get("bit_generator") == "PCG64":
                key = (st["state"]["state"], st["state"]["inc"], st["has_uint32"], st["uinteger"],
                       h, w, float(self.options.noise_gray), self._BANK, self._PAD)
                self._noise_bank, after = _noise_bank(key)
                self._rng.bit_generator.state = after
            else:
                self._noise_bank = _draw_noise_bank(self._rng, h, w, self.options.noise_gray, self._BANK, self._PAD)
        pos, neg = self._noise_bank[int(self._rng.integers(self._BANK))]
        dy, dx = (int(v) for v in self._rng.integers(0, self._PAD, 2))
        return cv2.subtract(cv2.add(img, pos[dy:dy + h, dx:dx + w]), neg[dy:dy + h, dx:dx + w])

    # --- truth -------------------------------------------------------------------------------
    def true_bearings(self, points_ned_m, pos_ned_m, q_wxyz) -> np.ndarray:
        """Body bearings (from the optical centre) of absolute NED points, Nx3."""
        C, _ = self.camera_pose(pos_ned_m, q_wxyz)
        R_nb = np.array(quat_to_rot(tuple(q_wxyz)), dtype=float).reshape(3, 3)
        d = (np.asarray(points_ned_m, dtype=float).reshape(-1, 3) - C) @ R_nb
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def true_pixels(self, points_ned_m, pos_ned_m, q_wxyz) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (Nx2) of absolute NED points and the in-front mask."""
        return self.camera.project_body(self.true_bearings(points_ned_m, pos_ned_m, q_wxyz))


def _pixel_grid(cam: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Every pixel's undistorted normalised x and y (float32, HxW each, read-only)."""
    w, h = cam.width_px, cam.height_px
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    xy = cam.normalized(np.stack([u.ravel(), v.ravel()], axis=1)).reshape(h, w, 2).astype(np.float32)
    grid = (xy[:, :, 0].copy(), xy[:, :, 1].copy())
    for a in grid:
        a.flags.writeable = False
    return grid


@functools.lru_cache(maxsize=4)
def _lens_grid(key: str, lens: tuple) -> tuple[np.ndarray, np.ndarray]:
    """_pixel_grid of a lens (width, height, K, dist, model; key: its repr): the mount does
    not enter it."""
    return _pixel_grid(CameraModel(*lens))


def _draw_noise_bank(rng: np.random.Generator, h: int, w: int, sigma: float, count: int, pad: int) -> tuple:
    """count pairs (positive part, negative part) of rounded Gaussian noise (sigma gray
    levels), (h + pad) x (w + pad) uint8 each, drawn from rng in order; read-only."""
    bank = []
    for _ in range(count):
        n = np.rint(rng.standard_normal((h + pad, w + pad), dtype=np.float32) * np.float32(sigma))
        pair = (np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8))
        for a in pair:
            a.flags.writeable = False
        bank.append(pair)
    return tuple(bank)


@functools.lru_cache(maxsize=4)
def _noise_bank(key: tuple) -> tuple:
    """(bank, PCG64 state after drawing it) for a PCG64 state and the bank's size and sigma
    (key: state, inc, has_uint32, uinteger, h, w, sigma, count, pad)."""
    state, inc, has_uint32, uinteger, h, w, sigma, count, pad = key
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = {"bit_generator": "PCG64", "state": {"state": state, "inc": inc},
                               "has_uint32": has_uint32, "uinteger": uinteger}
    bank = _draw_noise_bank(rng, h, w, sigma, count, pad)
    return bank, rng.bit_generator.state


def _line_kernel(dx: float, dy: float) -> np.ndarray:
    n = int(math.ceil(max(abs(dx), abs(dy)))) | 1
    k = np.zeros((n + 2, n + 2), np.float32)
    c = (n + 1) / 2.0
    steps = max(8, 4 * n)
    for s in np.linspace(-0.5, 0.5, steps):
        k[int(round(c + s * dy)), int(round(c + s * dx))] += 1.0
    return k / k.sum()


def target_renderer(camera: CameraModel, target: MarkerTarget, target_ned_m=(0.0, 0.0, 0.0),
                    options: RenderOptions = RenderOptions(), extra_markers: tuple = (), seed: int = 0) -> Renderer:
    """A renderer of the pad with the target's markers, its centre at target_ned_m (on the
    ground plane through it)."""
    tex = pad_texture(target, extra_markers=extra_markers, seed=seed)
    return Renderer(camera, tex, ground_d_m=target_ned_m[2], target_ned_m=target_ned_m, options=options)


def target_points_ned(target: MarkerTarget, target_ned_m=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Absolute NED positions of the target points."""
    return np.asarray(target.points_m, dtype=float) + np.asarray(target_ned_m, dtype=float)


def marker_corners_ned(target: MarkerTarget, target_ned_m=(0.0, 0.0, 0.0)) -> dict[int, np.ndarray]:
    """Marker id -> its 4 corners in NED (OpenCV order)."""
    t = np.asarray(target_ned_m, dtype=float)
    return {m: np.concatenate([c, np.zeros((4, 1))], axis=1) + t for m, c in target.marker_corners_ne().items()}


__all__ = ["RenderOptions", "PlaneTexture", "Renderer", "pad_texture", "ground_texture", "target_renderer",
           "target_points_ned", "marker_corners_ned", "CORNER_NE"]
