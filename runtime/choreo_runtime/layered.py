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

from typing import TYPE_CHECKING, Any, Tuple

import numpy as np

from .geometry import RuntimeInputError

if TYPE_CHECKING:
    from numpy.typing import NDArray


class LayeredScan:
    """One scan: `points_xy` (N, H, 2) float32 — ray n's hit among the surfaces of height class
    h, x and y in base_link at the stamp (NaN: no hit) — and the layers: `layer_z` (J,) float32
    heights and `layer_class` (J,) the class each layer shows. It stands for the (N · J, 3)
    cloud whose point n · J + j is (points_xy[n, layer_class[j]], layer_z[j])."""

    __slots__ = ("layer_class", "layer_z", "points_xy")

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
        self.layer_z = z
        self.layer_class = classes.astype(np.int64)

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
        z = self.layer_z
        band = z >= min_height_m
        band &= z <= max_height_m
        shown = self.layer_class[band]
        # Consecutive layers in the band showing the same class: one run, one point per ray.
        if len(shown):
            starts = np.concatenate(([0], np.nonzero(shown[1:] != shown[:-1])[0] + 1))
            run_class = shown[starts]
            run_count = np.diff(np.append(starts, len(shown)))
        else:
            run_class = run_count = np.empty(0, np.int64)
        candidates = self.points_xy[:, run_class, :].reshape(-1, 2)
        x = candidates[:, 0]
        y = candidates[:, 1]
        h = half_size_m
        keep = x <= h
        keep &= x >= -h
        keep &= y <= h
        keep &= y >= -h
        points: NDArray[Any] = np.compress(keep, candidates, axis=0)
        counts: NDArray[Any] = np.compress(keep, np.tile(run_count, self.points_xy.shape[0]))
        return points, counts
