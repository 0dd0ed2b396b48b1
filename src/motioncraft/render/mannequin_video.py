"""Mannequin previews: the skinned ``wooden`` mannequin of ``mannequin-x`` posed by the motion, rasterised in numpy.

The mesh (24k vertices, 48k triangles) is posed with ``Mannequin.vertices`` (SMPL-X parameters, the same
skeleton as :mod:`motioncraft.skeleton`) and drawn by :func:`rasterize`, a vectorised z-buffer rasteriser
with flat Lambert shading (light from the camera's upper left), over a checkered floor ray-cast per pixel.
The result is shown through :class:`~motioncraft.render.skeleton_video.PreviewFigure` for the same labels,
title, clock and trajectory as the skeleton style. Jaw and face do not move the mannequin.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from motioncraft.errors import MotionCraftError
from motioncraft.motion.layout import SLICES
from motioncraft.render.camera import ViewCamera
from motioncraft.render.skeleton_video import BACKGROUND, PreviewFigure, PreviewScene

__all__ = ["MannequinRenderer", "rasterize"]

WOOD = np.array([181, 113, 54], dtype=np.float32) / 255  # mannequin-x's "wood" palette
FLOOR_LIGHT = np.array([0.90, 0.88, 0.84], dtype=np.float32)
FLOOR_DARK = np.array([0.80, 0.78, 0.74], dtype=np.float32)
CHECKER = 0.5  # metres
FLOOR_FADE = (2.0, 4.0)  # metres from the follow centre where the floor starts / ends fading out
_BACKGROUND_RGB = np.array([int(BACKGROUND[i : i + 2], 16) / 255 for i in (1, 3, 5)], dtype=np.float32)
AMBIENT = 0.35
#: Frames posed per ``Mannequin.vertices`` call (bounds its (n, V, 4, 3, 3) intermediates to ~60 MB).
POSE_CHUNK = 4
#: Largest triangle bounding box (pixels) rasterised in one candidate grid; larger ones use bigger grids.
_SIZE_CLASSES = (2, 4, 8, 16, 32, 64, 128, 256, 512, 1024)


def _mannequin_class():
    try:
        from mannequin import Mannequin
    except ImportError:
        raise MotionCraftError("the mannequin style needs mannequin-x: pip install 'mannequin-x>=0.3,<0.4'") from None
    return Mannequin


class MannequinRenderer:
    """The posed wooden mannequin in every panel of a :class:`PreviewFigure`; :meth:`frames` yields RGB arrays."""

    def __init__(self, scene: PreviewScene):
        self.scene = scene
        data = scene.data
        self._shape = data[:, SLICES["betas"]].mean(0)
        self.model = _mannequin_class()("wooden", shape=self._shape, flat_hand_mean=True)
        self.faces = np.asarray(self.model.faces, dtype=np.int64)
        self.preview = PreviewFigure(scene, draw_floor=False)
        # figimage blits the panel at its pixel offset without resampling (imshow would resample every frame)
        self._images = [
            self.preview.figure.figimage(
                np.zeros((cam.height, cam.width, 3), np.uint8), xo=x0, yo=0, origin="upper", zorder=-1
            )
            for cam, x0 in zip(scene.cameras, scene.panel_offsets, strict=True)
        ]

    @property
    def num_frames(self) -> int:
        return self.scene.num_frames

    def pose(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """mannequin-x pose parameters for frames ``start:stop`` (body-models SMPL-X names)."""
        d = self.scene.data[start:stop]
        n = len(d)
        return {
            "body_pose": d[:, SLICES["pose_body"]].reshape(n, 21, 3),
            "hand_pose": d[:, SLICES["pose_hand"]].reshape(n, 30, 3),
            "head_pose": np.zeros((n, 3, 3)),
            "pelvis_rotation": d[:, SLICES["root_orient"]],
            "global_rotation": np.zeros((n, 3)),  # SMPL-X: root rotates about the pelvis at J0 + trans
            "global_translation": d[:, SLICES["trans"]],
            "shape": np.broadcast_to(self._shape, (n, 10)),
        }

    def vertices(self, start: int, stop: int) -> np.ndarray:
        """Posed mesh vertices ``(stop - start, V, 3)`` for frames ``start:stop``."""
        return np.asarray(self.model.vertices(self.pose(start, stop)), dtype=np.float64)

    def frames(self) -> Iterator[np.ndarray]:
        for start in range(0, self.num_frames, POSE_CHUNK):
            chunk = self.vertices(start, min(start + POSE_CHUNK, self.num_frames))
            for offset, verts in enumerate(chunk):
                yield self.draw(start + offset, verts)

    def draw(self, frame: int, vertices: np.ndarray) -> np.ndarray:
        self.preview.update(frame)
        for cam, image in zip(self.scene.cameras, self._images, strict=True):
            image.set_data(render_view(cam, frame, vertices, self.faces, self.scene.floor_y))
        return self.preview.to_array()


def render_view(cam: ViewCamera, frame: int, vertices: np.ndarray, faces: np.ndarray, floor_y: float) -> np.ndarray:
    """One panel ``(H, W, 3)`` uint8: checkered floor, then the shaded mesh where it is nearer than the floor."""
    xz, floor_depth = cam.floor_hits(frame, floor_y)
    xz = xz.astype(np.float32)
    checker = (np.floor(xz[..., 0] / CHECKER) + np.floor(xz[..., 1] / CHECKER)) % 2 > 0
    # fade the floor into the background with distance from the follow centre
    dist = np.hypot(xz[..., 0] - np.float32(cam.centres[frame, 0]), xz[..., 1] - np.float32(cam.centres[frame, 2]))
    fade = np.clip((dist - FLOOR_FADE[0]) / (FLOOR_FADE[1] - FLOOR_FADE[0]), 0.0, 1.0)[..., None]
    image = np.where(checker[..., None], FLOOR_DARK, FLOOR_LIGHT)
    image += fade * (_BACKGROUND_RGB - image)
    depth = np.where(fade[..., 0] < 1.0, floor_depth, np.inf)

    pixels, z = cam.project(vertices, frame)
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    # the mannequin is closed and wound counter-clockwise seen from outside: cull triangles facing away
    # (halves the work; the nearest triangle at a pixel is always a front face)
    front = np.flatnonzero(normals @ cam.forward < 0)
    normals = normals[front] / np.maximum(np.linalg.norm(normals[front], axis=1, keepdims=True), 1e-12)
    light = -cam.forward + 0.6 * cam.up - 0.4 * cam.right
    light /= np.linalg.norm(light)
    shade = AMBIENT + (1 - AMBIENT) * np.clip(normals @ light, 0.0, 1.0)
    colours = shade[:, None] * WOOD
    visible = faces[front]
    pix, face = rasterize(pixels[visible], z[visible], (cam.height, cam.width), depth_limit=depth)
    flat = image.reshape(-1, 3)
    flat[pix] = colours[face]
    return (flat.reshape(cam.height, cam.width, 3) * 255 + 0.5).astype(np.uint8)


def rasterize(
    triangles: np.ndarray, depths: np.ndarray, shape: tuple[int, int], *, depth_limit: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Z-buffer rasterisation: which triangle is nearest at every covered pixel centre.

    ``triangles`` ``(T, 3, 2)`` pixel coordinates (x right, y down; pixel ``(r, c)`` has its centre at
    ``(c + 0.5, r + 0.5)``), ``depths`` ``(T, 3)`` per-vertex depth (smaller is nearer), ``shape`` ``(H, W)``.
    Pixels whose nearest depth is not below ``depth_limit`` ``(H, W)`` are dropped. Returns flat pixel
    indices ``(N,)`` into ``H * W`` and the winning triangle of each. Triangles are grouped by bounding-box
    size so each group is tested on one ``(T_k, k, k)`` grid of candidate pixels, all vectorised.
    """
    height, width = shape
    triangles, depths = np.asarray(triangles, np.float32), np.asarray(depths, np.float32)  # float32: 1.5x faster
    lo = np.floor(triangles.min(axis=1) - 0.5).astype(np.int64) + 1  # first pixel index whose centre may be inside
    hi = np.floor(triangles.max(axis=1) - 0.5).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [width - 1, height - 1])
    extent = (hi - lo).max(axis=1) + 1
    e0 = triangles[:, 2] - triangles[:, 1]
    e1 = triangles[:, 0] - triangles[:, 2]
    area = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
    keep = (extent > 0) & (np.abs(area) > 1e-12)
    all_pix, all_depth, all_face = [], [], []
    lower = 0
    for size in _SIZE_CLASSES:
        group = np.flatnonzero(keep & (extent > lower) & (extent <= size))
        lower = size
        if group.size == 0:
            continue
        steps = np.arange(size)
        cx = lo[group, 0, None, None] + steps[None, None, :]  # (T, 1, k)
        cy = lo[group, 1, None, None] + steps[None, :, None]  # (T, k, 1)
        px, py = cx + 0.5, cy + 0.5
        tri = triangles[group]
        # barycentric weights of each vertex from the edge functions of the opposite edge
        weights = []
        for a, b in ((1, 2), (2, 0), (0, 1)):
            ax_, ay_ = tri[:, a, 0, None, None], tri[:, a, 1, None, None]
            bx_, by_ = tri[:, b, 0, None, None], tri[:, b, 1, None, None]
            weights.append((bx_ - ax_) * (py - ay_) - (by_ - ay_) * (px - ax_))
        w = np.stack(weights) / area[group, None, None]  # (3, T, k, k)
        inside = (w >= -1e-9).all(axis=0) & (cx <= hi[group, 0, None, None]) & (cy <= hi[group, 1, None, None])
        t, r, c = np.nonzero(inside)
        z = (w[:, t, r, c] * depths[group[t]].T).sum(axis=0)
        all_pix.append(cy[t, r, 0] * width + cx[t, 0, c])
        all_depth.append(z)
        all_face.append(group[t])
    if not all_pix:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    pix, depth, face = np.concatenate(all_pix), np.concatenate(all_depth), np.concatenate(all_face)
    order = np.lexsort((depth, pix))
    pix, depth, face = pix[order], depth[order], face[order]
    first = np.ones(len(pix), dtype=bool)
    first[1:] = pix[1:] != pix[:-1]
    pix, depth, face = pix[first], depth[first], face[first]
    if depth_limit is not None:
        visible = depth < depth_limit.reshape(-1)[pix]
        pix, face = pix[visible], face[visible]
    return pix, face
