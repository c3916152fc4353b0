"""Occupancy labels and surface samples for training and evaluation (NOCS frame).

Inside tests are made part by part and OR-ed (so touching or overlapping parts
are fine). Each part's test is prepared once, in the part's own frame
(:class:`PartInside`), and posed shapes are evaluated by mapping the query
points back into each part's frame (:class:`OccupancyShape`), so no mesh is
copied, moved or re-indexed per pose.

Two methods, chosen per part when it is prepared:

- **ray parity** (embree) for a watertight, consistently oriented part whose
  bodies' bounding boxes do not overlap (every procedural part): exact there,
  and ~10x faster than the winding number on thin parts where most noisy samples
  sit close to the surface (measured: 37 ms vs 490 ms for 32k points on a laptop,
  identical labels). Rays are cast only for points near the surface: a grid over
  the part (:class:`_RegionGrid`, made once) labels every point in a cell that
  no triangle's bounding box touches by its connected region of such cells, each
  region labelled by one ray test (the surface cannot pass between two points of
  one region, so their parity is the same).
- **|generalised winding number| > 0.5** otherwise, on the part cleaned once
  (:func:`clean_soup`). Real PartNet-Mobility parts are soups of many
  double-sided, open, overlapping, inconsistently oriented pieces: the raw
  winding number of a double-sided surface cancels to ~0 everywhere (measured on
  a real laptop: 13,624 of the base's 13,629 triangles have an opposite twin, and
  every label was 0). After cleaning, each piece is one-sided and faces outward,
  so a closed or nearly closed piece gives w ~ 1 inside, two overlapping pieces 2,
  and a piece left inverted -1: the magnitude is what counts. The hierarchy
  (``igl.FastWindingNumberBVH``) is built once per part, not once per call.
"""

from __future__ import annotations

import atexit
import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import igl
import numpy as np
import trimesh
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

#: A point is inside where the magnitude of the generalised winding number exceeds one half
#: (w ~ 1 inside a closed piece, ~0 outside, +-0.5 right at an open sheet).
WINDING_THRESHOLD = 0.5
#: Vertices closer than this (per coordinate, as a fraction of the part's bounding-box diagonal)
#: are one vertex: pieces stored as separate files share positions, not indices, and a face and
#: its opposite twin are only recognised once they share vertex indices. 1e-7 of a 0.5 m part
#: is 50 nm, far below any modelled detail and above float32 rounding of OBJ coordinates (~3e-8).
#: A face thinner than this (height over its longest edge) is degenerate: no area, no normal.
MERGE_TOLERANCE = 1e-7
#: Accuracy of igl's fast winding number (its documented recommendation; larger is slower).
WINDING_ACCURACY = 2.0
#: Taylor expansion order of igl's far field (its default).
WINDING_ORDER = 2
#: Patches whose outward measure is below this fraction of (area x size of their piece) are flat
#: relative to their own piece (a lone panel): they are oriented against the whole part instead.
FLAT_TOLERANCE = 1e-6
#: Prepared parts kept for repeated :func:`inside` / :func:`inside_parts` calls on the same meshes
#: (a 2e5-triangle part's hierarchy takes ~0.3 s to build and tens of MB).
CACHE_SIZE = 8
#: Cells per axis of a parity part's region grid (:class:`_RegionGrid`): finer cells leave fewer
#: points to the rays near the surface but cost more to make (made once per part). Measured on
#: oven parts (0.4-1.3k triangles; 36,864 points per pose, half of them near the surface): 32, 48
#: and 64 cells: 18.5, 14.2 and 12.8 ms per pose against 30 with every point cast (14, 27 and 30 ms to
#: make per instance; laptop 9.9 / 7.5 / 7.9 against 14-17, eyeglasses 13.6 / 14.2 / 14.4 against
#: 20-23), labels identical on 983,040 points per category.
GRID_CELLS = 48
#: trimesh's fixed parity-ray direction, rotated with the points into a part's frame so that a
#: posed part casts geometrically the same rays as the posed mesh would.
PARITY_DIRECTION = np.array([0.4395064455, 0.617598629942, 0.652231566745])
#: Margin of a triangle's box in the region grid, in cells: far above float64 rounding of the cell
#: index, far below a cell.
_GRID_MARGIN = 1e-6


def _check_points(points) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"expected points of shape (N, 3), got {points.shape}")
    return points


def _apply(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ matrix[:3, :3].T + matrix[:3, 3]


# ---------------------------------------------------------------------------- cleaning
def clean_soup(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A triangle soup made one-sided, consistently wound and outward, for the winding number.

    vertices (V, 3) float, faces (F, 3) int, any frame; returns (V', 3) float64 and (F', 3) int64
    in the same frame. Steps: merge coincident vertices (:data:`MERGE_TOLERANCE`), drop degenerate
    faces, keep one face of each set with the same three vertices (duplicates and opposite twins),
    orient faces consistently across manifold edges (``igl.bfs_orient``), then turn each such patch
    to face away from the centroid of the piece it belongs to.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return vertices, faces
    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    vertices, _, _, faces = igl.remove_duplicate_vertices(vertices, faces, MERGE_TOLERANCE * diagonal)
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    faces = faces[trimesh.triangles.nondegenerate(vertices[faces], height=MERGE_TOLERANCE * diagonal)]
    if len(faces) == 0:
        return vertices, faces
    # One face per vertex triple, in the winding of the copy kept (fixed next).
    _, keep, _ = igl.unique_simplices(faces)
    faces = faces[np.sort(keep)]
    faces, patches = igl.bfs_orient(faces)
    return vertices, _orient_patches(vertices, faces, patches.astype(np.int64))


def _orient_patches(vertices: np.ndarray, faces: np.ndarray, patches: np.ndarray) -> np.ndarray:
    """Flip each patch (consistently wound, faces (F, 3)) whose faces on the whole point towards
    the centroid of its piece (vertex-connected component) rather than away from it.

    Hand-made because ``igl.orient_outward`` measures each patch against the patch's own
    centroid: a planar patch, split off a piece at a non-manifold edge (pieces that meet along an
    edge, a wall in a box), then gets an arbitrary side. For a closed patch the measure is three
    times its signed volume whatever the reference point, so closed pieces come out exactly as
    outward as ``orient_outward`` would make them.
    """
    n_vertices = len(vertices)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_vertices, n_vertices))
    _, vertex_piece = connected_components(graph, directed=False)
    piece = vertex_piece[faces[:, 0]]
    tri = vertices[faces]
    centre = tri.mean(axis=1)
    vector_area = 0.5 * np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (F, 3) normal x area
    area = np.linalg.norm(vector_area, axis=1)

    def centroids(groups: np.ndarray) -> np.ndarray:
        weight = np.bincount(groups, area).clip(1e-300)
        return np.stack([np.bincount(groups, area * centre[:, k]) for k in range(3)], axis=1) / weight[:, None]

    def outward(reference: np.ndarray) -> np.ndarray:
        return np.bincount(patches, np.einsum("fk,fk->f", centre - reference, vector_area),
                           minlength=patches.max() + 1)

    measure = outward(centroids(piece)[piece])
    size = np.linalg.norm(np.ptp(vertices, axis=0))
    flat = np.abs(measure) <= FLAT_TOLERANCE * np.bincount(patches, area) * size
    if flat.any():
        whole = outward(centroids(np.zeros(len(faces), dtype=np.int64))[0])
        measure[flat] = whole[flat]
    faces = faces.copy()
    flip = measure[patches] < 0
    faces[flip] = faces[flip][:, ::-1]
    return faces


# ---------------------------------------------------------------------------- one part
def _parity_is_exact(mesh: trimesh.Trimesh) -> bool:
    """True where ray parity labels ``mesh`` right: watertight, consistently wound, and no two
    bodies whose bounding boxes overlap (parity would cancel an overlap of two bodies)."""
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        return False
    if mesh.body_count == 1:
        return True
    boxes = np.array([body.bounds for body in mesh.split(only_watertight=False)])  # (B, 2, 3)
    low, high = boxes[:, 0], boxes[:, 1]
    overlap = np.all((low[:, None] <= high[None]) & (low[None] <= high[:, None]), axis=-1)
    return int(overlap.sum()) == len(boxes)  # only each box with itself


class _RegionGrid:
    """Which points of a closed part need a ray test, and the label of those that do not.

    A ``cells``^3 grid over the part's bounding box (its own frame); a cell is *near* the
    surface where the bounding box of any triangle touches it (closed cells, with a margin of
    :data:`_GRID_MARGIN` cells, so that a triangle on the plane between two cells marks both).
    The other cells form face-connected regions that no triangle enters or touches, so the
    inside label is constant over each region (for a closed surface, parity changes only across
    it); one ray test at a cell centre labels a whole region.

    Hand-made: no library here labels points by regions of a surface-free grid (trimesh's voxels
    fill a solid, scipy's ``ndimage.label`` only finds the regions).
    """

    def __init__(self, triangles: np.ndarray, bounds: np.ndarray, cells: int, label_points):
        self.low = bounds[0]
        self.cells = cells
        extent = bounds[1] - bounds[0]
        self.size = np.where(extent > 0, extent, 1.0) / cells
        lo = np.floor((triangles.min(axis=1) - self.low) / self.size - _GRID_MARGIN).astype(np.int64)
        hi = np.floor((triangles.max(axis=1) - self.low) / self.size + _GRID_MARGIN).astype(np.int64)
        lo, hi = lo.clip(0, cells - 1), hi.clip(0, cells - 1) + 1  # half-open cell ranges per triangle
        # Mark every triangle's box of cells at once: +-1 at its 8 corners, then a prefix sum per axis.
        count = np.zeros((cells + 1,) * 3, np.int32)
        for corner in range(8):
            pick = [(corner >> axis) & 1 for axis in range(3)]
            index = tuple(np.where(pick[axis], hi[:, axis], lo[:, axis]) for axis in range(3))
            np.add.at(count, index, (-1) ** sum(pick))
        near = count.cumsum(0).cumsum(1).cumsum(2)[:cells, :cells, :cells] > 0
        self.region, _ = ndimage.label(~near)  # 0 = near the surface, then the regions 1, 2, ...
        labels, first = np.unique(self.region.ravel(), return_index=True)
        first = first[labels > 0]  # a cell of each region, in label order
        centres = self.low + (np.stack(np.unravel_index(first, near.shape), axis=1) + 0.5) * self.size
        self.inside = np.concatenate([[False], label_points(centres)])  # label 0: near the surface

    def lookup(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(labels (N,) bool, exact (N,) bool: the points left to a ray test) of ``points`` (N, 3)
        in the grid's box (part frame)."""
        index = np.floor((points - self.low) / self.size).astype(np.int64).clip(0, self.cells - 1)
        region = self.region[index[:, 0], index[:, 1], index[:, 2]]
        return self.inside[region], region == 0


class PartInside:
    """The inside test of one part mesh, prepared once in the mesh's own frame.

    ``method`` is ``"parity"``, ``"winding"`` (see the module docstring) or ``"empty"``.
    """

    def __init__(self, mesh: trimesh.Trimesh):
        vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self.bounds = np.zeros((2, 3))
        if len(faces) == 0:
            self.method = "empty"
            return
        own = trimesh.Trimesh(vertices, faces, process=False)  # the caller may mutate theirs
        self.bounds = own.bounds.copy()
        if _parity_is_exact(own):
            self.method, self.mesh, self.bvh = "parity", own, None  # bvh: built if a ray is ambiguous
            self.grid = None  # made on the first query
            return
        # Every piece is turned outward, even in a closed, consistently wound mesh: an inverted piece
        # overlapping another is far more common in real assets than a cavity modelled as an
        # inward-facing inner surface (which this fills; no procedural part has one).
        clean_vertices, clean_faces = clean_soup(vertices, faces)
        self.faces = len(clean_faces)
        if self.faces == 0:
            self.method = "empty"
            return
        self.method = "winding"
        self.bvh = igl.FastWindingNumberBVH()
        self.bvh.init(clean_vertices, clean_faces, WINDING_ORDER)

    def _parity(self, points: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """Ray parity in the part's frame, rays cast both ways along ``direction``, for the points
        the region grid leaves to a ray test (the others take their region's label).

        Hand-made after ``trimesh.ray.ray_util.contains_points`` (same rays, same rule) because
        trimesh re-casts a ray whose two directions disagree in an unseeded random direction, or,
        given a direction, not at all (labelling it outside). Here such rays (an edge or vertex hit
        twice or missed, ~1 in 1e5 near-surface points) get the winding number, exact on a closed
        surface and deterministic.
        """
        result = np.zeros(len(points), dtype=bool)
        near = np.all((points >= self.bounds[0]) & (points <= self.bounds[1]), axis=1)
        if not near.any():
            return result
        if self.grid is None:
            self.grid = _RegionGrid(self.mesh.triangles, self.bounds, GRID_CELLS,
                                    lambda centres: self._cast(centres, PARITY_DIRECTION))
        boxed = points[near]
        labels, exact = self.grid.lookup(boxed)
        if exact.any():
            labels[exact] = self._cast(boxed[exact], direction)
        result[near] = labels
        return result

    def _cast(self, origins: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(N,) bool: ray parity of ``origins`` (N, 3) inside the part's box (see :meth:`_parity`)."""
        if len(origins) == 0:
            return np.zeros(0, dtype=bool)
        directions = np.tile(direction, (len(origins), 1))
        _, index_ray = self.mesh.ray.intersects_id(np.vstack([origins, origins]),
                                                   np.vstack([directions, -directions]), multiple_hits=True)
        hits = np.bincount(index_ray, minlength=2 * len(origins)).reshape(2, -1)
        odd = hits % 2 == 1
        agree = odd[0] == odd[1]
        broken = ~agree & ~(hits == 0).any(axis=0)  # one way out to free space: outside
        labels = odd[0] & agree
        if broken.any():
            if self.bvh is None:
                self.bvh = igl.FastWindingNumberBVH()
                self.bvh.init(np.ascontiguousarray(self.mesh.vertices, dtype=np.float64),
                              np.ascontiguousarray(self.mesh.faces, dtype=np.int64), WINDING_ORDER)
            w = self.bvh.winding_number(np.ascontiguousarray(origins[broken]), WINDING_ACCURACY)
            labels[broken] = np.abs(w) > WINDING_THRESHOLD
        return labels

    def __call__(self, points: np.ndarray, pose: np.ndarray | None = None) -> np.ndarray:
        """(N,) bool: inside the part at ``points`` (N, 3) float64.

        pose: (4, 4) similarity (rotation x uniform scale + translation) placing the part's frame
            in the points' frame (e.g. NOCS from part at some articulation); None = the points are
            in the part's own frame.
        """
        points = _check_points(points)
        result = np.zeros(len(points), dtype=bool)
        if self.method == "empty" or len(points) == 0:
            return result
        direction = PARITY_DIRECTION
        if pose is not None:
            inverse = np.linalg.inv(np.asarray(pose, dtype=np.float64))
            points = _apply(inverse, points)
            direction = inverse[:3, :3] @ PARITY_DIRECTION
            direction /= np.linalg.norm(direction)
        if self.method == "parity":
            return self._parity(points, direction)
        # Nothing outside the surface's bounding box is enclosed by it.
        near = np.all((points >= self.bounds[0]) & (points <= self.bounds[1]), axis=1)
        if near.any():
            w = self.bvh.winding_number(np.ascontiguousarray(points[near]), WINDING_ACCURACY)
            result[near] = np.abs(w) > WINDING_THRESHOLD
        return result


_PREPARED: OrderedDict[bytes, PartInside] = OrderedDict()
# Free the BVHs before the interpreter's shutdown: nanobind reports instances still alive at
# exit as leaks (a page of warnings after every run).
atexit.register(_PREPARED.clear)


def prepare_inside(mesh: trimesh.Trimesh) -> PartInside:
    """The prepared inside test of ``mesh``, reused while its vertices and faces are unchanged
    (a per-process cache of :data:`CACHE_SIZE` parts keyed by their content)."""
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    digest = hashlib.blake2b(vertices.tobytes(), digest_size=16)
    digest.update(np.int64(len(vertices)).tobytes())
    digest.update(faces.tobytes())
    key = digest.digest()
    if key in _PREPARED:
        _PREPARED.move_to_end(key)
        return _PREPARED[key]
    prepared = PartInside(mesh)
    _PREPARED[key] = prepared
    while len(_PREPARED) > CACHE_SIZE:
        _PREPARED.popitem(last=False)
    return prepared


def inside(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) bool: ``points`` (N, 3), in the mesh's frame, inside ``mesh`` (method: module docstring)."""
    points = _check_points(points)
    return prepare_inside(mesh)(points)


def inside_parts(meshes: list[trimesh.Trimesh], points: np.ndarray) -> np.ndarray:
    """(N,) bool: inside any of ``meshes`` (one frame with ``points`` (N, 3))."""
    points = _check_points(points)
    result = np.zeros(len(points), dtype=bool)
    for mesh in meshes:
        if len(mesh.faces) == 0:
            continue
        result[~result] = prepare_inside(mesh)(points[~result])
    return result


def part_volume(mesh: trimesh.Trimesh, samples: int, rng: np.random.Generator) -> float:
    """Volume enclosed by ``mesh`` (its units cubed) as its inside test sees it: exact for a part
    labelled by ray parity, else the inside fraction of ``samples`` uniform points in its bounding
    box times the box's volume (relative standard error sqrt((1 - q) / (q samples)) at fill q)."""
    test = prepare_inside(mesh)
    if test.method == "empty":
        return 0.0
    if test.method == "parity":
        return abs(float(test.mesh.volume))
    low, high = test.bounds
    points = low + rng.random((samples, 3)) * (high - low)
    return float(test(points).mean() * np.prod(high - low))


class SurfaceSampler:
    """Area-weighted uniform points on one mesh's surface, prepared once for many draws.

    Each draw consumes ``rng`` exactly as ``rng.choice(len(faces), count, p=areas / areas.sum())``
    followed by two ``rng.random(count)`` and gives the same points to the last bit as drawing
    each face's corners afresh: numpy's ``choice`` with ``p`` is this ``cdf.searchsorted`` over
    ``rng.random``, and each face's origin and edge vectors are computed once here instead of per
    point (issue 19: surface sampling was ~5 ms of an oven pose's 38 ms of occupancy).
    """

    def __init__(self, mesh: trimesh.Trimesh):
        areas = mesh.area_faces
        total = areas.sum()
        if not (np.isfinite(total) and total > 0):
            raise ValueError(f"cannot sample the surface of a mesh of area {total} ({len(areas)} faces)")
        self.cdf = (areas / total).cumsum()
        self.cdf /= self.cdf[-1]
        tri = mesh.triangles
        self.origin, self.edge1, self.edge2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        self.normals = mesh.face_normals

    def draw(self, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``count`` points (count, 3) and their faces' normals (count, 3)."""
        faces = self.cdf.searchsorted(rng.random(count), side="right")
        u, v = rng.random(count), rng.random(count)
        flip = u + v > 1.0
        u, v = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - v, v)
        points = (self.origin.take(faces, axis=0) + u[:, None] * self.edge1.take(faces, axis=0)
                  + v[:, None] * self.edge2.take(faces, axis=0))
        return points, self.normals.take(faces, axis=0)


def sample_surface(mesh: trimesh.Trimesh, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points uniformly on the surface (area-weighted) and their face normals, (count, 3) each."""
    return SurfaceSampler(mesh).draw(count, rng)


@dataclass
class OccupancySamples:
    """points (N, 3) and labels (N,) uint8 (1 = inside); surface points/normals (S, 3)."""

    points: np.ndarray
    labels: np.ndarray
    surface_points: np.ndarray
    surface_normals: np.ndarray


# ---------------------------------------------------------------------------- a shape of parts
class OccupancyShape:
    """A shape made of rigid parts, each prepared once in its own frame, evaluated in any pose.

    parts: meshes, each in its own frame (e.g. an :class:`~datagen.articulated.ArticulatedObject`'s
    part meshes: object frame at the zero configuration). A pose is (P, 4, 4) similarities placing
    each part in the output frame, e.g. ``frame.matrix @ obj.part_transforms(values)`` for NOCS.
    """

    def __init__(self, parts: list[trimesh.Trimesh]):
        self.parts = [(np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64))
                      for m in parts]
        self.tests = [prepare_inside(m) for m in parts]

    def _poses(self, poses) -> np.ndarray:
        poses = np.asarray(poses, dtype=np.float64)
        if poses.shape != (len(self.parts), 4, 4):
            raise ValueError(f"expected part poses of shape ({len(self.parts)}, 4, 4), got {poses.shape}")
        return poses

    def inside(self, points: np.ndarray, poses) -> np.ndarray:
        """(N,) bool: ``points`` (N, 3), output frame, inside any part placed by ``poses`` (P, 4, 4)."""
        points, poses = _check_points(points), self._poses(poses)
        result = np.zeros(len(points), dtype=bool)
        for test, pose in zip(self.tests, poses, strict=True):
            result[~result] = test(points[~result], pose)
        return result

    def posed_mesh(self, poses) -> trimesh.Trimesh:
        """All parts placed by ``poses`` (P, 4, 4) as one mesh (parts' faces in order), output frame."""
        poses = self._poses(poses)
        vertices = np.concatenate([_apply(pose, v) for (v, _), pose in zip(self.parts, poses, strict=True)])
        offsets = np.cumsum([0] + [len(v) for v, _ in self.parts[:-1]])
        faces = np.concatenate([f + o for (_, f), o in zip(self.parts, offsets, strict=True)])
        return trimesh.Trimesh(vertices, faces, process=False)

    def samples(self, poses, volume: tuple[np.ndarray, np.ndarray], near: int, uniform: int, surface: int,
                sigmas: tuple[float, float], rng: np.random.Generator) -> OccupancySamples:
        """Training samples of the shape posed by ``poses`` (see :func:`occupancy_samples`)."""
        low, high = (np.asarray(v, dtype=np.float64) for v in volume)
        surface_of = SurfaceSampler(self.posed_mesh(poses))
        half = near // 2
        base, _ = surface_of.draw(near, rng)
        sigma = np.concatenate([np.full(half, sigmas[0]), np.full(near - half, sigmas[1])])
        noisy = base + rng.normal(size=base.shape) * sigma[:, None]
        box = low + rng.random((uniform, 3)) * (high - low)
        points = np.concatenate([noisy, box])
        labels = self.inside(points, poses).astype(np.uint8)
        surface_points, normals = surface_of.draw(surface, rng)
        return OccupancySamples(points, labels, surface_points, normals)


def occupancy_samples(parts: list[trimesh.Trimesh], volume: tuple[np.ndarray, np.ndarray], near: int, uniform: int,
                      surface: int, sigmas: tuple[float, float], rng: np.random.Generator) -> OccupancySamples:
    """Training samples of the shape made of ``parts`` (NOCS frame): ``near`` noisy surface points (half per sigma),
    ``uniform`` points in the axis-aligned ``volume`` (low (3,), high (3,)), and ``surface`` points
    with normals. To sample one shape in many poses, prepare it once with :class:`OccupancyShape`."""
    return OccupancyShape(parts).samples(np.tile(np.eye(4), (len(parts), 1, 1)), volume, near, uniform, surface,
                                         sigmas, rng)
