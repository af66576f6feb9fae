"""USD: one stage for the run, time-sampled at the scene's frame rate (time code = frame number,
timeCodesPerSecond = fps), Y up, metres.

    /fissure                      Xform, the default prim
    /fissure/Looks/<material>     a UsdPreviewSurface per material, and <material>_interior for its
                                  crack faces
    /fissure/pieces/piece_<id>    a Mesh per fragment id, for every piece that exists in any
                                  frame exported

One prim per piece rather than one mesh with a `piece` primvar: a fragment keeps its id from frame
to frame (its lowest tet's), so each piece is an object of its own in Blender and Houdini that can
be selected, shaded and simulated further (Houdini names it by its prim: `name`), while the crack
faces that open inside it change only its own topology. Each piece's points, faceVertexCounts,
faceVertexIndices, `velocities` (Houdini's `v`), primvars `rest` (rest positions, for solid
textures; vertex), `materialId`, `crack` and `displayColor` (uniform: one per face) are sampled at
every frame it exists in, and its face subsets (`materialBind` family, one per material and side)
bind the looks. Before a piece exists, and once it no longer does, it is an empty mesh: an
importer that reads the topology per frame (Blender's Mesh Sequence Cache, Houdini) shows it only
while it exists."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fissure.app.export.pieces import pieces, velocities
from fissure.app.export.run_folder import RunFolder


def write(run: RunFolder, path: Path, each_frame) -> None:
    from pxr import Sdf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(run.fps)
    stage.SetFramesPerSecond(run.fps)
    stage.SetStartTimeCode(run.frames[0])
    stage.SetEndTimeCode(run.frames[-1])
    root = UsdGeom.Xform.Define(stage, "/fissure")
    stage.SetDefaultPrim(root.GetPrim())
    root.GetPrim().SetCustomDataByKey("fissure:scene", run.scene)
    UsdGeom.Scope.Define(stage, "/fissure/pieces")
    looks = _Looks(stage, run)
    prims: dict[int, _PiecePrim] = {}
    first = run.frames[0]
    for k, frame in run.each():
        present = {piece.fragment: piece for piece in pieces(frame)}
        v = velocities(frame)
        for fid, piece in present.items():
            if fid not in prims:
                prims[fid] = _PiecePrim(stage, Sdf.Path(f"/fissure/pieces/{piece.name}"), fid, first, k)
        for fid, prim in prims.items():
            if fid in present:
                prim.sample(frame, present[fid], v, k, looks)
            else:
                prim.absent(k)
        each_frame()
    stage.GetRootLayer().Save()


class _Looks:
    """The UsdPreviewSurface materials, made as the pieces first use them."""

    def __init__(self, stage, run: RunFolder):
        from pxr import UsdGeom

        self.stage, self.run, self.made = stage, run, {}
        UsdGeom.Scope.Define(stage, "/fissure/Looks")
        for m in range(len(run.materials)):
            self.material(m, 0), self.material(m, 1)

    def colour(self, material: int, crack: int) -> tuple:
        look = self.run.material(material)
        return look.interior if crack else look.surface

    def face_colours(self, material: np.ndarray, crack: np.ndarray) -> np.ndarray:
        """f32[k, 3] the colour of each face of these materials and sides."""
        n = int(material.max()) + 1 if len(material) else 0
        table = np.array([[self.colour(m, c) for c in (0, 1)] for m in range(n)], np.float32).reshape(n, 2, 3)
        return table[material.astype(np.int64), crack.astype(np.int64)]

    def material(self, material: int, crack: int):
        from pxr import Gf, Sdf, UsdShade

        key = (material, crack)
        if key not in self.made:
            look = self.run.material(material)
            name = f"{look.name}_interior" if crack else look.name
            mat = UsdShade.Material.Define(self.stage, f"/fissure/Looks/{name}")
            shader = UsdShade.Shader.Define(self.stage, f"/fissure/Looks/{name}/PreviewSurface")
            shader.CreateIdAttr("UsdPreviewSurface")
            shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*self.colour(*key)))
            metal = look.metallic and not crack
            shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(1.0 if metal else 0.0)
            shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.35 if metal else 0.6)
            mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
            mat.GetPrim().SetCustomDataByKey("fissure:material", material)
            self.made[key] = mat
        return self.made[key]


class _PiecePrim:
    """One piece's Mesh and its face subsets; `first` is the first frame exported, `born` the frame
    the piece first appears in."""

    def __init__(self, stage, path, fragment: int, first: int, born: int):
        from pxr import Sdf, UsdGeom

        self.mesh = UsdGeom.Mesh.Define(stage, path)
        self.mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        self.mesh.GetPrim().CreateAttribute("fissure:fragment", Sdf.ValueTypeNames.Int, custom=True).Set(fragment)
        api = UsdGeom.PrimvarsAPI(self.mesh)
        self.rest = api.CreatePrimvar("rest", Sdf.ValueTypeNames.Point3fArray, UsdGeom.Tokens.vertex)
        self.material_id = api.CreatePrimvar("materialId", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform)
        self.crack = api.CreatePrimvar("crack", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform)
        self.colour = self.mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
        self.subsets = {}
        self.first = first
        self.shown = False
        if born > first:
            self._empty(first)

    def sample(self, frame, piece, v, t, looks: _Looks) -> None:
        from pxr import Vt

        m = self.mesh
        m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(frame.positions[piece.vertices]), t)
        m.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(v[piece.vertices]), t)
        m.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(piece.faces), 3, np.int32)), t)
        m.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(piece.faces.reshape(-1).astype(np.int32)), t)
        self.rest.Set(Vt.Vec3fArray.FromNumpy(frame.rest[piece.vertices]), t)
        self.material_id.Set(Vt.IntArray.FromNumpy(piece.material.astype(np.int32)), t)
        self.crack.Set(Vt.IntArray.FromNumpy(piece.crack.astype(np.int32)), t)
        self.colour.Set(Vt.Vec3fArray.FromNumpy(looks.face_colours(piece.material, piece.crack)), t)
        groups = {(mat, crack): faces for mat, crack, faces in piece.groups()}
        for key in groups:
            if key not in self.subsets:
                self._subset(key, looks, t)
        for key, subset in self.subsets.items():
            faces = groups.get(key)
            indices = np.arange(faces.start, faces.stop, dtype=np.int32) if faces else np.zeros(0, np.int32)
            subset.GetIndicesAttr().Set(Vt.IntArray.FromNumpy(indices), t)
        self.shown = True

    def absent(self, t) -> None:
        if self.shown:
            self._empty(t)
            self.shown = False

    def _subset(self, key, looks: _Looks, t) -> None:
        from pxr import UsdGeom, UsdShade, Vt

        material, crack = key
        name = f"material_{material}" + ("_interior" if crack else "")
        subset = UsdGeom.Subset.Define(self.mesh.GetPrim().GetStage(), self.mesh.GetPath().AppendChild(name))
        subset.CreateElementTypeAttr(UsdGeom.Tokens.face)
        subset.CreateFamilyNameAttr("materialBind")
        UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(looks.material(material, crack))
        if t > self.first:  # not there before
            subset.CreateIndicesAttr().Set(Vt.IntArray(), self.first)
        self.subsets[key] = subset
        if len(self.subsets) == 1:
            UsdShade.MaterialBindingAPI.Apply(self.mesh.GetPrim()).Bind(looks.material(material, crack))
            UsdGeom.Subset.SetFamilyType(self.mesh, "materialBind", UsdGeom.Tokens.nonOverlapping)

    def _empty(self, t) -> None:
        from pxr import Vt

        m = self.mesh
        for attr in (m.GetPointsAttr(), m.GetVelocitiesAttr(), self.rest.GetAttr(), self.colour.GetAttr()):
            attr.Set(Vt.Vec3fArray(), t)
        for attr in (m.GetFaceVertexCountsAttr(), m.GetFaceVertexIndicesAttr(), self.material_id.GetAttr(),
                     self.crack.GetAttr(), *(subset.GetIndicesAttr() for subset in self.subsets.values())):
            attr.Set(Vt.IntArray(), t)
