"""From a FragmentFrame to an sRGB image: host preparation (albedo, bounds, views; numpy), vertex
normals, shadow map, camera raster, shading (supersample filter and sRGB encoding fused in). Device
buffers live in a Renderer and are reused across frames; the kernels take ndarrays, so nothing
recompiles when sizes change."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import taichi as ti

from fissure.render import normals, raster, shade
from fissure.render.camera import Camera, Light, View, camera_view, light_view, shadow_fit_points
from fissure.render.fragfile import FragmentFrame, read_fragments
from fissure.render.imageio import write_png
from fissure.render.looks import Look, pack_all
from fissure.render.primitives import merge
from fissure.render.style import Style, face_albedo, look_tints

PLAIN = Look()

SHADOW_BIAS_TEXELS = 1.5  # depth bias, in shadow-map texels
SHADOW_OFFSET_TEXELS = 1.0  # lookup point pushed along the normal, in texels
FADE_START, FADE_END = 3.0, 8.0  # ground fades into the background between these many scene sizes


@dataclass
class Prepared:
    """Host-side arrays the kernels read (f32/i32, C-contiguous; at least one row each so that
    empty frames still make valid kernel arguments)."""

    points: np.ndarray
    faces: np.ndarray
    albedo: np.ndarray  # plain faces: their colour; faces with a look: their fragment's tint
    flat: np.ndarray
    n_faces: int
    lo: np.ndarray  # scene bounds
    hi: np.ndarray
    rest: np.ndarray = None  # rest position per shading vertex
    face_look: np.ndarray = None  # i32[K]: row of `looks` (the material id), -1: plain
    looks: np.ndarray = None  # f32[M, ROW_WIDTH] packed looks (render.looks.pack_all)
    face_field: np.ndarray = None  # i32[K]: slot of the supplied field the face needs, -1: none
    field_materials: tuple = ()  # material id of each field slot
    face_size: np.ndarray = None  # f32[K]: its fragment's size over its material's largest (relative_sizes)

    @property
    def size(self) -> float:
        """Diagonal of the scene bounds (1 for an empty frame): the length scale of the frame."""
        return max(float(np.linalg.norm(self.hi - self.lo)), 1e-3) if self.n_faces else 1.0


def prepare(frame: FragmentFrame, style: Style, albedo: np.ndarray | None = None, plain_tail: int = 0,
            field_materials=()) -> Prepared:
    """`albedo` (linear RGB per face) replaces the look's colours (previews, diagnostics): every
    face is then plain. The last `plain_tail` faces (colliders) are plain whatever their material.
    `field_materials`: the material ids a rest-space field is supplied for."""
    k = len(frame.faces)
    if k == 0:
        one = np.zeros((1, 3), np.float32)
        none = np.full(1, -1, np.int32)
        return Prepared(one, np.zeros((1, 3), np.int32), one, np.zeros(1, np.int32), 0, np.zeros(3), np.zeros(3),
                        rest=one, face_look=none, looks=pack_all((), 1), face_field=none,
                        face_size=np.zeros(1, np.float32))
    crack_face = frame.face_crack
    materials = frame.face_material.astype(np.int64)
    n_mat = int(materials.max()) + 1
    has_look = np.array([not look_of(style, m).plain for m in range(n_mat)])
    face_look = np.where(has_look[materials], materials, -1).astype(np.int32)
    if albedo is not None:
        face_look[:] = -1
    if plain_tail:
        face_look[k - plain_tail:] = -1
    if albedo is None:
        albedo = face_albedo(frame.face_fragment, crack_face, style, materials)
        looked = face_look >= 0
        if looked.any():
            strength = np.array([look_of(style, m).get("tint") or 0.0 for m in range(n_mat)])
            albedo[looked] = look_tints(frame.face_fragment[looked], crack_face[looked], strength[materials[looked]])
        if plain_tail:
            albedo[k - plain_tail:] = np.asarray(style.collider_color, np.float32)
    else:
        albedo = np.ascontiguousarray(np.clip(albedo, 0.0, 1.0), dtype=np.float32).reshape(k, 3)
    slots = {m: i for i, m in enumerate(m for m in field_materials if m < n_mat and has_look[m])}
    slot_of = np.array([slots.get(m, -1) for m in range(n_mat)], np.int32)
    face_field = np.where(face_look >= 0, slot_of[np.maximum(face_look, 0)], -1).astype(np.int32)
    points, rest, faces = shading_vertices(frame)
    return Prepared(
        points=points, faces=faces, albedo=albedo,
        flat=crack_face.astype(np.int32), n_faces=k,
        lo=frame.positions.min(axis=0).astype(float), hi=frame.positions.max(axis=0).astype(float),
        rest=rest, face_look=face_look, looks=pack_all(style.looks, n_mat, tuple(slots)), face_field=face_field,
        field_materials=tuple(slots), face_size=relative_sizes(frame, materials, k - plain_tail))


def piece_sizes(frame: FragmentFrame, n_faces: int | None = None) -> np.ndarray:
    """f32[n_fragments]: the diagonal of each fragment's rest bounding box (m), what a look knows of
    how big a piece is (a wood's splinters), over the vertices of the first n_faces faces (the
    colliders drawn after them number their pieces from 0 too); 0 for an id with none."""
    used = np.zeros(len(frame.rest), bool)
    used[frame.faces[:n_faces].reshape(-1)] = True
    fragment, rest = frame.fragment[used], frame.rest[used]
    order = np.argsort(fragment, kind="stable")  # each piece's vertices in one run: reduceat per run
    fragment, rest = fragment[order], rest[order]
    size = np.zeros(frame.n_fragments, np.float32)
    if len(fragment):
        ids, starts = np.unique(fragment, return_index=True)
        extent = np.maximum.reduceat(rest, starts, axis=0) - np.minimum.reduceat(rest, starts, axis=0)
        size[ids] = np.linalg.norm(extent, axis=1)
    return size


def relative_sizes(frame: FragmentFrame, materials: np.ndarray, n_faces: int) -> np.ndarray:
    """f32[K]: the size of each face's fragment (piece_sizes) over the largest among the fragments
    of the first n_faces faces of its material: 1 for the biggest piece, small for a chip."""
    size = piece_sizes(frame, n_faces)[frame.face_fragment]
    relative = np.ones(len(size), np.float32)
    for m in np.unique(materials[:n_faces]):
        mine = materials == m
        largest = size[:n_faces][mine[:n_faces]].max()
        if largest > 0:
            relative[mine] = size[mine] / largest
    return relative


def look_of(style: Style, material: int) -> Look:
    return style.looks[material] if material < len(style.looks) else PLAIN


def shading_vertices(frame: FragmentFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, their rest positions and triangles with a vertex per (file vertex, crack flag,
    material): smooth normals are averaged over the outer faces of one material only, so the rim
    of a crack and a boundary between materials stay sharp although a fragment's surface shares
    its vertices."""
    n_mat = int(frame.face_material.max()) + 1
    corner_key = (frame.faces.astype(np.int64) * n_mat + frame.face_material[:, None]) * 2 + frame.face_crack[:, None]
    keys, inverse = np.unique(corner_key.reshape(-1), return_inverse=True)
    points = np.ascontiguousarray(frame.positions[keys // 2 // n_mat])
    rest = np.ascontiguousarray(frame.rest[keys // 2 // n_mat])
    return points, rest, inverse.reshape(-1, 3).astype(np.int32)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


class Renderer:
    """Keeps the device buffers (key buffers, shadow map, projected vertices, normals) between frames."""

    def __init__(self):
        self._buffers: dict[str, ti.Ndarray] = {}

    def _buffer(self, name, shape, dtype, grow_rows=False) -> ti.Ndarray:
        """A device buffer of `shape`; with grow_rows, any buffer with at least shape[0] rows does
        (capacity doubles), because the kernels only index the rows they are given."""
        have = self._buffers.get(name)
        if have is not None and (tuple(have.shape) == tuple(shape)
                                 or (grow_rows and have.shape[0] >= shape[0] and have.shape[1:] == shape[1:])):
            return have
        if grow_rows:
            shape = (max(shape[0], 2 * (have.shape[0] if have is not None else 0)),) + tuple(shape[1:])
        self._buffers[name] = ti.ndarray(dtype, shape)
        return self._buffers[name]

    def render(self, frame: FragmentFrame, camera: Camera, light: Light, style: Style, res=(640, 480),
               timings: dict | None = None, albedo: np.ndarray | None = None, plain_tail: int = 0,
               fields: dict | None = None) -> np.ndarray:
        """uint8 [H, W, 3] sRGB. `timings`, if given, receives ms per phase (host, shadow, raster,
        shade); it adds a device sync between phases. `albedo` overrides the faces' colours (and
        their looks); the last `plain_tail` faces are drawn plain. `fields`: {material id:
        function of rest points f64[n, 3] -> values [n] in [0, 1]}, evaluated on the host at every
        sample of that material whose look uses a field (a steak's fat)."""
        width, height = _check_res(res)
        clock = _Clock(timings)
        prep = prepare(frame, style, albedo, plain_tail, tuple(sorted(fields or {})))
        ss = int(style.supersample)
        cam = camera_view(camera, width * ss, height * ss)
        sun = light_view(light, shadow_fit_points(prep.lo, prep.hi, style.ground_height, light, style.ground),
                         style.shadow_map)
        clock.lap("host")
        rows = max(len(prep.points), 1)
        screen = self._buffer("screen", (rows, 3), ti.f32, grow_rows=True)
        vertex_normals = self._vertex_normals(prep, rows)
        shadow_keys = self._buffer("shadow_keys", (style.shadow_map, style.shadow_map), ti.i64)
        self._rasterise(prep, sun, screen, shadow_keys)
        clock.lap("shadow")
        keys = self._buffer("keys", (height * ss, width * ss), ti.i64)
        self._rasterise(prep, cam, screen, keys)
        clock.lap("raster")
        values = self._field_values(prep, keys, cam, fields or {}) if prep.field_materials else None
        clock.lap("fields") if values is not None else None
        rgb = np.empty((height, width, 3), np.uint8)
        shade.shade(keys, shadow_keys, prep.points, vertex_normals, prep.faces, prep.albedo, prep.flat,
                    shade.SRGB_THRESHOLDS, shade.SRGB_START, rgb, ss, _view_arg(cam),
                    _lights_arg(light, camera, prep, style), _shadow_arg(sun, prep.n_faces > 0),
                    _scene_arg(prep, style), prep.rest, prep.face_look, prep.face_size, prep.looks,
                    values if values is not None else _NO_FIELD, int(values is not None),
                    int(bool((prep.face_look >= 0).any())))
        clock.lap("shade")
        return rgb

    @staticmethod
    def _field_values(prep: Prepared, keys, cam: View, fields: dict) -> np.ndarray:
        """f32[H*ss, W*ss]: each supplied field at the rest position under every sample that needs
        it (0 elsewhere). The host evaluates them (numpy, deterministic), so the field can be any
        function of rest space: app passes the impurity layer's own sampler."""
        shape = tuple(keys.shape)
        rest = np.zeros(shape + (3,), np.float32)
        slot = np.empty(shape, np.int32)
        shade.rest_samples(keys, prep.points, prep.faces, prep.rest, prep.face_field, rest, slot, _view_arg(cam))
        values = np.zeros(shape, np.float32)
        for i, material in enumerate(prep.field_materials):
            where = slot == i
            if where.any():
                got = np.asarray(fields[material](rest[where].astype(np.float64)), dtype=np.float64)
                values[where] = np.clip(got, 0.0, 1.0)
        return values

    def _vertex_normals(self, prep: Prepared, rows: int):
        sums = self._buffer("normal_sums", (rows, 3), ti.i64, grow_rows=True)
        result = self._buffer("normals", (rows, 3), ti.f32, grow_rows=True)
        if prep.n_faces:
            raster.fill_i64(sums, 0)
            # no face's cross product exceeds the squared scene diagonal: that maps to 2**FIXED_POINT_BITS
            scale = 2.0 ** normals.FIXED_POINT_BITS / prep.size ** 2
            normals.accumulate(prep.points, prep.faces, sums, scale)
            normals.finish(sums, result, len(prep.points))
        return result

    @staticmethod
    def _rasterise(prep: Prepared, view: View, screen, keys) -> None:
        raster.fill_i64(keys, raster.EMPTY_KEY)
        if prep.n_faces:
            raster.project(prep.points, screen, _view_arg(view))
            raster.rasterise(screen, prep.faces, keys, int(view.perspective))


class _Clock:
    def __init__(self, timings):
        self.timings = timings
        self.last = time.perf_counter()

    def lap(self, name):
        if self.timings is None:
            return
        ti.sync()
        now = time.perf_counter()
        self.timings[name] = 1e3 * (now - self.last)
        self.last = now


def _check_res(res) -> tuple[int, int]:
    width, height = (int(v) for v in res)
    if width < 1 or height < 1 or (width, height) != tuple(res):
        raise ValueError(f"res = {res}: expected (width, height), positive integers")
    return width, height


def _view_arg(view: View):
    return raster.ViewArg(**view.as_struct())


def _lights_arg(light: Light, camera: Camera, prep: Prepared, style: Style):
    centre = (prep.lo + prep.hi) / 2
    # the fill comes from the camera's side and a little above, so faces the key misses still read
    fill_dir = _unit(_unit(np.subtract(camera.position, centre)) + np.array([0.0, 0.5, 0.0]))
    return shade.LightsArg(key_dir=_unit(light.direction), key=light.intensity, fill_dir=fill_dir,
                           fill=light.fill * light.intensity, ambient=light.ambient, specular=style.specular,
                           shininess=style.shininess)


def _shadow_arg(sun: View, enabled: bool):
    texel = 1.0 / sun.scale
    return shade.ShadowArg(view=_view_arg(sun), bias=SHADOW_BIAS_TEXELS * texel, offset=SHADOW_OFFSET_TEXELS * texel,
                           enabled=int(enabled))


def _scene_arg(prep: Prepared, style: Style):
    centre = (prep.lo + prep.hi) / 2
    return shade.SceneArg(ground=int(style.ground), ground_height=style.ground_height,
                          ground_albedo=style.ground_color, centre=centre, fade_start=FADE_START * prep.size,
                          fade_end=FADE_END * prep.size, sky_top=style.background_top,
                          sky_bottom=style.background_bottom)


_shared: Renderer | None = None
_NO_FIELD = np.zeros((1, 1), np.float32)


def render_frame(frame: FragmentFrame, camera: Camera, light: Light, style: Style, res=(640, 480),
                 albedo: np.ndarray | None = None, colliders: FragmentFrame | None = None,
                 fields: dict | None = None) -> np.ndarray:
    """uint8 [H, W, 3] sRGB image of every fragment in `frame` (device buffers shared per process);
    `albedo` (linear RGB per face) replaces the look's colours; `colliders` are drawn too, in the
    style's collider colour. A camera on a path is taken where it is at the frame's time."""
    global _shared
    if _shared is None:
        _shared = Renderer()
    camera = camera.at(frame.time)
    tail = 0
    if colliders is not None and len(colliders.faces):
        own = albedo
        if own is None:
            own = face_albedo(frame.face_fragment, frame.face_crack, style, frame.face_material.astype(np.int64))
        collider_albedo = np.tile(np.asarray(style.collider_color, np.float32), (len(colliders.faces), 1))
        frame = merge(frame, colliders, frame=frame.frame, time=frame.time)
        tail = len(colliders.faces)
        if albedo is not None or all(look.plain for look in style.looks):
            albedo = np.concatenate([np.asarray(own, np.float32).reshape(-1, 3), collider_albedo])
        # else the looks are prepared with the frame, and the colliders are its plain tail
    return _shared.render(frame, camera, light, style, res, albedo=albedo, plain_tail=tail, fields=fields)


def render_file(ply_path, png_path, camera: Camera, light: Light, style: Style, res=(640, 480),
                colliders_path=None, fields: dict | None = None) -> None:
    """Render one fragment file (and a colliders file, if given) to a PNG, written atomically.
    FrameFileError for a bad PLY. `fields` as for Renderer.render."""
    colliders = read_fragments(colliders_path) if colliders_path is not None else None
    write_png(png_path, render_frame(read_fragments(ply_path), camera, light, style, res, colliders=colliders,
                                     fields=fields))
