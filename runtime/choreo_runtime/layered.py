"""A 2D LIDAR scan extruded into horizontal layers, handed over without building the cloud.

The thesis turned its 2D scans into a 3D cloud by repeating every ray's hit in layers 10 cm
apart (a layer at height z shows the nearest surface at least z tall). Such a cloud holds each
x, y many times over: the simulator's 256 rays in 21 layers are 5,376 points for at most
256 × (height classes) distinct ones. A `LayeredScan` is that cloud in its compact form — per
ray the hit of every height class, and per layer its height and the class it shows — and
`crop` cuts it exactly as `safety.crop_cloud` cuts the full cloud, returning each surviving
x, y once with how many times it occurs (in the cloud's order: by ray, then by layer). The
safety results are those of the full cloud; `cloud()` builds it when it is wanted.

A real robot's LIDAR driver delivers a PointCloud2 (an (N, 3) array); this form is for
simulators. Python 3.8 and numpy only, like the rest of the runtime.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple

import numpy as np

from .geometry import RuntimeInputError

if TYPE_CHECKING:
    from numpy.typing import NDArray


class LayeredScan:
    """One scan: `points_xy` (N, H, 2) float32 — ray n's hit among the surfaces of height class
    h, x and y in base_link at the stamp (NaN: no hit) — and the layers: `layer_z` (J,) float32
    heights and `layer_class` (J,) the class each layer shows. It stands for the (N · J, 3)
    cloud whose point n · J + j is (points_xy[n, layer_class[j]], layer_z[j])."""

    __slots__ = ("_cropped", "layer_class", "layer_z", "points_xy")

    def __init__(self, points_xy: NDArray[Any], layer_z: NDArray[Any], layer_class: Any) -> None:
        points = np.asarray(points_xy)
        z = np.asarray(layer_z)
        classes = np.asarray(layer_class)
        if points.ndim != 3 or points.shape[2] != 2 or points.dtype != np.float32:
            raise RuntimeInputError(
                "a layered scan's points must be float32 of shape (rays, classes, 2), "
                "got {} {}".format(points.dtype, points.shape)
            )
        if z.ndim != 1 or z.dtype != np.float32 or classes.shape != z.shape:
            raise RuntimeInputError(
                "a layered scan's layers must be float32 heights (J,) with a class each, "
                "got {} {} and {}".format(z.dtype, z.shape, classes.shape)
            )
        if classes.dtype.kind not in "iu" or (
            len(classes) and (classes.min() < 0 or classes.max() >= points.shape[1])
        ):
            raise RuntimeInputError(
                "a layered scan's layer classes must index its {} height classes".format(
                    points.shape[1]
                )
            )
        self.points_xy = points
        # Own read-only copies: `_runs` remembers its answer for these very arrays.
        self.layer_z = z.copy()
        self.layer_z.flags.writeable = False
        self.layer_class = classes.astype(np.int64)
        self.layer_class.flags.writeable = False
        self._cropped: Optional[Tuple[Tuple[float, float, float], Any]] = None

    @classmethod
    def fleet(
        cls, points_xy: NDArray[Any], layer_z: NDArray[Any], layer_class: Any
    ) -> List[LayeredScan]:
        """The scans of several LIDARs at once: `points_xy` (R, N, H, 2), one scan per first
        index, all with the same layers (checked once, not per robot)."""
        points = np.asarray(points_xy)
        if points.ndim != 4:
            raise RuntimeInputError(
                "a fleet's layered scans must have shape (robots, rays, classes, 2), got {}".format(
                    points.shape
                )
            )
        if len(points) == 0:
            return []
        first = cls(points[0], layer_z, layer_class)
        out = [first]
        for r in range(1, len(points)):
            scan = cls.__new__(cls)
            scan.points_xy = points[r]
            scan.layer_z = first.layer_z
            scan.layer_class = first.layer_class
            scan._cropped = None
            out.append(scan)
        return out

    def __len__(self) -> int:
        """The number of points of the cloud it stands for."""
        return int(self.points_xy.shape[0] * self.layer_z.shape[0])

    def cloud(self) -> NDArray[Any]:
        """The (N · J, 3) float32 cloud, by ray and then by layer (a view of column-major
        storage, so that each column is contiguous)."""
        n_rays, n_layers = self.points_xy.shape[0], len(self.layer_z)
        columns = np.empty((3, n_rays, n_layers), np.float32)
        columns[0] = self.points_xy[:, self.layer_class, 0]
        columns[1] = self.points_xy[:, self.layer_class, 1]
        columns[2] = self.layer_z
        out: NDArray[Any] = columns.reshape(3, n_rays * n_layers).T
        return out

    def crop(
        self, half_size_m: float, min_height_m: float, max_height_m: float
    ) -> Tuple[NDArray[Any], NDArray[Any]]:
        """(points_xy (K, 2) float32, counts (K,)): the x, y of the cloud's points inside the
        square of half side `half_size_m` and the height band, each once with its number of
        occurrences, in the cloud's order; `np.repeat(points_xy, counts, axis=0)` is exactly
        `safety.crop_cloud` of the cloud. The same float32 comparisons as crop_cloud's."""
        key = (half_size_m, min_height_m, max_height_m)
        if self._cropped is not None and self._cropped[0] == key:
            # The same scan handed over again (a simulator whose robots all stand still).
            known: Tuple[NDArray[Any], NDArray[Any]] = self._cropped[1]
            return known
        run_class, every = self._runs(min_height_m, max_height_m)
        n_rays = self.points_xy.shape[0]
        candidates = self.points_xy.take(run_class, axis=1).reshape(n_rays * len(run_class), 2)
        # |x| ≤ h is x ≤ h and x ≥ −h exactly (NaN fails both).
        inside = np.abs(candidates) <= half_size_m
        keep = inside[:, 0] & inside[:, 1]
        points: NDArray[Any] = candidates.compress(keep, axis=0)
        counts: NDArray[Any] = every.compress(keep)
        points.flags.writeable = False  # handed out again: nobody may change them
        counts.flags.writeable = False
        self._cropped = (key, (points, counts))
        return points, counts

    def _runs(self, min_height_m: float, max_height_m: float) -> Tuple[NDArray[Any], NDArray[Any]]:
        """(classes, counts): the runs of consecutive layers in the height band that show the
        same class — one point per ray each — and every candidate point's count (by ray, then
        by run). The same for every scan of a LIDAR, so remembered."""
        z = self.layer_z
        n_rays = self.points_xy.shape[0]
        last = _LAST_RUNS[0]
        if (
            last is not None
            and last[0] is z
            and last[1] is self.layer_class
            and last[2] == (min_height_m, max_height_m, n_rays)
        ):
            return last[3]  # the layers of the scans before (a fleet's share them)
        key = (z.tobytes(), self.layer_class.tobytes(), min_height_m, max_height_m, n_rays)
        known = _RUNS.get(key)
        if known is not None:
            _LAST_RUNS[0] = (z, self.layer_class, (min_height_m, max_height_m, n_rays), known)
            return known
        band = z >= min_height_m
        band &= z <= max_height_m
        run_class: List[int] = []
        run_count: List[int] = []
        shows = self.layer_class.tolist()
        for j, inside in enumerate(band.tolist()):
            if not inside:
                continue
            shown = shows[j]
            if run_class and run_class[-1] == shown:
                run_count[-1] += 1
            else:
                run_class.append(shown)
                run_count.append(1)
        every = np.empty((n_rays, len(run_count)), np.int64)
        every[:] = run_count
        runs = (np.array(run_class, np.int64), every.reshape(-1))
        if len(_RUNS) >= 64:
            _RUNS.clear()
        _RUNS[key] = runs
        _LAST_RUNS[0] = (z, self.layer_class, (min_height_m, max_height_m, n_rays), runs)
        return runs


_RUNS: Dict[Tuple[bytes, bytes, float, float, int], Tuple[NDArray[Any], NDArray[Any]]] = {}
"""`LayeredScan._runs` of the layer arrangements seen."""
_LAST_RUNS: List[
    Optional[
        Tuple[
            NDArray[Any], NDArray[Any], Tuple[float, float, int], Tuple[NDArray[Any], NDArray[Any]]
        ]
    ]
] = [None]
"""The last `_RUNS` answer with the (read-only) layer arrays it was for: the scans of a
fleet share them, and a lookup by their bytes costs more than the crop's arithmetic."""
