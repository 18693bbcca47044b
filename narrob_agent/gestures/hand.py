"""The open-hand classifier of the Stop gesture: depth image -> Haar-like features -> AdaBoost.

As in Medina-Catzin et al.: keep what is near the sensor (the hand held out is the nearest
thing), find the hand's limits, cut a square around it, scale it to 30 x 30, take Haar-like
features of five templates (two bars across and down, three bars across and down, the
diagonal four-square) from its integral image (``skimage.feature``) and let AdaBoost pick
30 weak learners (decision stumps, ``sklearn.ensemble.AdaBoostClassifier``).

Differences from the paper, on purpose: the depth cut is relative (``band_m`` behind the
nearest reading) rather than a fixed 80 cm, so a hand at 0.5 m or 1.2 m is found alike; the
cut-out keeps the depth (nearer is brighter) rather than a binary mask; and AdaBoost is
trained on an evenly spread subset of the 394,725 features a 30 x 30 image has
(``max_features``, 4,000 by default: all of them cost about 1 s an image), while a trained
model computes only the 30 features its stumps use.

A fitted model is saved as ``.npz`` (numbers and strings only, read with
``allow_pickle=False``, written atomically) and predicts without scikit-learn's objects.
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_open

__all__ = ["HAAR_TYPES", "OpenHandClassifier", "crop_hand", "crop_hands", "load_depth_png", "haar_features",
           "DEPTH_UNIT_SR305_M"]

#: The paper's five templates, in scikit-image's names.
HAAR_TYPES = ("type-2-x", "type-2-y", "type-3-x", "type-3-y", "type-4")
#: The SR305 images' depth unit (0.125 mm a count).
DEPTH_UNIT_SR305_M = 0.000125
_MODEL_FORMAT = "narrob-open-hand"
_MODEL_VERSION = 1
_MAX_RECTS = 4


def load_depth_png(path: str | os.PathLike, depth_unit_m: float = DEPTH_UNIT_SR305_M) -> np.ndarray:
    """A 16-bit depth PNG as float32 metres (0 = no reading)."""
    import imageio.v3 as iio

    if not (isinstance(depth_unit_m, (int, float)) and math.isfinite(depth_unit_m) and depth_unit_m > 0):
        raise NarrobError(f"depth image {path}: the depth unit must be a positive number of metres; "
                          f"got {depth_unit_m!r}")
    try:
        raw = iio.imread(Path(path))
    except FileNotFoundError:
        raise NarrobError(f"depth image {path}: no such file") from None
    except Exception as exc:  # noqa: BLE001 - imageio raises many kinds for a file that is not an image
        raise NarrobError(f"depth image {path}: cannot read it as an image ({exc})") from None
    if raw.ndim != 2 or raw.dtype not in (np.uint16, np.uint8, np.int32, np.float32):
        raise NarrobError(f"depth image {path}: expected one channel of depth (16-bit), got "
                          f"shape {raw.shape} {raw.dtype}")
    return (raw.astype(np.float32) * np.float32(depth_unit_m))


def crop_hand(depth_m: np.ndarray, size: int = 30, band_m: float = 0.06, upright: bool = True) -> np.ndarray | None:
    """The hand cut-out (size, size) in [0, 1] from a depth image (metres, 0 = no reading).

    Keeps readings within ``band_m`` behind the nearest one, takes the largest connected
    part of them (the hand and the forearm's end, not a stray pixel), cuts a square around
    it and scales it; brightness is nearness within the band. None when there is nothing.

    ``upright`` turns the cut-out so that the hand's long axis is vertical with its nearer end
    (the hand held out, not the forearm behind it) on top: people hold a hand out at any
    angle, and Haar-like templates are not invariant to turning.
    """
    from skimage.measure import label
    from skimage.transform import resize

    d = np.asarray(depth_m, dtype=np.float32)
    if d.ndim != 2:
        raise NarrobError(f"crop_hand: a depth image is 2-D; got shape {d.shape}")
    valid = np.isfinite(d) & (d > 0)
    if valid.sum() < 20:
        return None
    near = float(np.percentile(d[valid], 0.2))       # not the very nearest: noise spikes
    mask = valid & (d <= near + band_m)
    labels = label(mask, connectivity=2)
    counts = np.bincount(labels.ravel())
    counts[0] = 0
    if counts.max() < 20:
        return None
    blob = labels == counts.argmax()
    value = np.where(blob, np.clip((near + band_m - d) / band_m, 0.0, 1.0), 0.0).astype(np.float32)
    if upright:
        value = _upright(value, blob)
        blob = value > 0.02
        if blob.sum() < 20:
            return None
    rows, cols = np.flatnonzero(blob.any(1)), np.flatnonzero(blob.any(0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    side = max(r1 - r0, c1 - c0)
    rc, cc = (r0 + r1) // 2, (c0 + c1) // 2
    top, left = rc - side // 2, cc - side // 2
    square = np.zeros((side, side), dtype=np.float32)
    # Paste the part of the square that lies inside the image (the rest stays empty).
    sr0, sc0 = max(top, 0), max(left, 0)
    sr1, sc1 = min(top + side, value.shape[0]), min(left + side, value.shape[1])
    square[sr0 - top:sr1 - top, sc0 - left:sc1 - left] = value[sr0:sr1, sc0:sc1]
    return resize(square, (size, size), anti_aliasing=True, preserve_range=True).astype(np.float32)


def _upright(value: np.ndarray, blob: np.ndarray) -> np.ndarray:
    """``value`` turned about the blob's centre so that its long axis is vertical and its
    brighter (nearer) end is on top; the image grows so nothing is cut off."""
    from skimage.transform import rotate

    r, c = np.nonzero(blob)
    w = value[r, c].astype(np.float64) + 1e-6
    rm, cm = np.average(r, weights=w), np.average(c, weights=w)
    cov = np.cov(np.vstack([c - cm, r - rm]), aweights=w)
    evals, evecs = np.linalg.eigh(cov)
    ax, ay = evecs[:, int(np.argmax(evals))]          # long axis (columns, rows)
    angle = math.degrees(math.atan2(ay, ax))          # from the image's x axis, rows down
    # Rotating by (angle + 90) degrees counter-clockwise brings the long axis upright.
    rows_, cols_ = np.flatnonzero(blob.any(1)), np.flatnonzero(blob.any(0))
    pad = int(math.hypot(rows_[-1] - rows_[0], cols_[-1] - cols_[0])) // 2 + 2
    top, left = max(int(rm) - pad, 0), max(int(cm) - pad, 0)
    window = np.zeros((2 * pad + 1, 2 * pad + 1), dtype=np.float32)
    part = value[top:int(rm) + pad + 1, left:int(cm) + pad + 1]
    oy, ox = top - (int(rm) - pad), left - (int(cm) - pad)
    window[oy:oy + part.shape[0], ox:ox + part.shape[1]] = part
    turned = rotate(window, angle + 90.0, order=1, preserve_range=True).astype(np.float32)
    on = turned > 0.02
    rr = np.nonzero(on)[0]
    if len(rr):
        mid = (rr.min() + rr.max()) / 2
        upper = turned[:int(mid)][on[:int(mid)]]
        lower = turned[int(mid):][on[int(mid):]]
        if upper.size and lower.size and lower.mean() > upper.mean():
            turned = turned[::-1, ::-1].copy()
    return turned


def crop_hands(images, size: int = 30, band_m: float = 0.06, upright: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Cut-outs (n, size, size) of many images, and (n,) whether a hand was found in each."""
    crops = np.zeros((len(images), size, size), dtype=np.float32)
    found = np.zeros(len(images), dtype=bool)
    for i, image in enumerate(images):
        c = crop_hand(image, size, band_m, upright)
        if c is not None:
            crops[i], found[i] = c, True
    return crops, found


@functools.lru_cache(maxsize=4)
def _all_coords(size: int, max_features: int | None):
    """Feature types (m,) and coordinates (m, object) of an evenly spread subset, per template.

    Remembered (read-only): listing every feature of a 30x30 square takes seconds, and each
    training asks again for the same ones.
    """
    from skimage.feature import haar_like_feature_coord

    types, coords = [], []
    for kind in HAAR_TYPES:
        c, t = haar_like_feature_coord(size, size, kind)
        if max_features is not None:
            keep = np.unique(np.linspace(0, len(c) - 1, max(1, max_features // len(HAAR_TYPES))).astype(int))
            c, t = c[keep], t[keep]
        coords.append(c)
        types.append(t)
    all_types, all_coords = np.concatenate(types), np.concatenate(coords)
    all_types.flags.writeable = False
    all_coords.flags.writeable = False
    return all_types, all_coords


def haar_features(crops: np.ndarray, feature_types: np.ndarray, feature_coords: np.ndarray) -> np.ndarray:
    """Haar-like features (n, m) of cut-outs (n, s, s), from each one's integral image."""
    from skimage.feature import haar_like_feature
    from skimage.transform import integral_image

    crops = np.asarray(crops, dtype=np.float64)
    out = np.empty((len(crops), len(feature_types)), dtype=np.float64)
    s = crops.shape[-1]
    for i, crop in enumerate(crops):
        out[i] = haar_like_feature(integral_image(crop), 0, 0, s, s, feature_type=feature_types,
                                   feature_coord=feature_coords)
    return out


def _coords_to_array(coords) -> np.ndarray:
    """Object array of rectangle lists -> int array (m, 4, 2, 2), padded with -1."""
    out = np.full((len(coords), _MAX_RECTS, 2, 2), -1, dtype=np.int32)
    for i, rects in enumerate(coords):
        for j, rect in enumerate(rects):
            out[i, j] = np.asarray(rect)
    return out


def _array_to_coords(arr: np.ndarray) -> np.ndarray:
    coords = np.empty(len(arr), dtype=object)
    for i, rects in enumerate(arr):
        coords[i] = [[tuple(int(v) for v in r[0]), tuple(int(v) for v in r[1])] for r in rects if r[0, 0] >= 0]
    return coords


class OpenHandClassifier(ClassifierMixin, BaseEstimator):
    """Open hand (1) or not (0) from a depth image, the paper's Haar features + AdaBoost.

    Parameters:
        n_estimators: Weak learners (decision stumps) AdaBoost keeps (the paper's 30).
        image_size: Side of the hand cut-out in pixels (the paper's 30).
        max_features: Haar-like features offered to AdaBoost (spread evenly over the five
            templates); None for all of them (slow).
        band_m: Depth kept behind the nearest reading when cutting the hand out (6 cm: the
            hand and the wrist, little of the forearm; on synthetic data 4, 6, 8, 10 and 15 cm
            gave 88.7, 89.0, 86.7, 85.3 and 80.3% held-out accuracy).
        learning_rate: AdaBoost's shrinkage.
        upright: Turn each cut-out so the hand's long axis is vertical, nearer end up (see
            :func:`crop_hand`).
        random_state: Seed for AdaBoost.

    Attributes (after :meth:`fit` or :meth:`load`): ``classes_`` (0, 1), ``stump_types_``,
    ``stump_coords_`` (the features the stumps use), ``stump_threshold_``, ``stump_left_``
    and ``stump_right_`` (the class below/above the threshold), ``stump_weight_``.

    ``fit``/``predict`` take depth images (n, H, W) in metres (or a list of them); an image
    with nothing in it is "not open".
    """

    def __init__(self, n_estimators: int = 30, image_size: int = 30, max_features: int | None = 4000,
                 band_m: float = 0.06, learning_rate: float = 1.0, random_state: int | None = 0,
                 upright: bool = True):
        self.n_estimators = n_estimators
        self.upright = upright
        self.image_size = image_size
        self.max_features = max_features
        self.band_m = band_m
        self.learning_rate = learning_rate
        self.random_state = random_state

    def _check_params(self) -> None:
        if not (isinstance(self.n_estimators, (int, np.integer)) and 1 <= self.n_estimators <= 10_000):
            raise NarrobError(f"OpenHandClassifier: n_estimators must be 1-10000; got {self.n_estimators!r}")
        if not (isinstance(self.image_size, (int, np.integer)) and 4 <= self.image_size <= 64):
            raise NarrobError(f"OpenHandClassifier: image_size must be 4-64 pixels; got {self.image_size!r}")
        if self.max_features is not None and not (isinstance(self.max_features, (int, np.integer))
                                                  and self.max_features >= len(HAAR_TYPES)):
            raise NarrobError(f"OpenHandClassifier: max_features must be None or at least 5; got {self.max_features!r}")
        if not (isinstance(self.band_m, (int, float)) and 0.01 <= self.band_m <= 1.0):
            raise NarrobError(f"OpenHandClassifier: band_m must be 0.01-1 m; got {self.band_m!r}")
        if not (isinstance(self.learning_rate, (int, float)) and self.learning_rate > 0):
            raise NarrobError(f"OpenHandClassifier: learning_rate must be > 0; got {self.learning_rate!r}")

    def crops(self, images) -> tuple[np.ndarray, np.ndarray]:
        """The hand cut-outs this model sees, and where a hand was found."""
        return crop_hands(images, self.image_size, self.band_m, bool(self.upright))

    def fit(self, images, y) -> OpenHandClassifier:
        """Train on depth images and labels (1 open hand, 0 not). Returns self."""
        from sklearn.ensemble import AdaBoostClassifier
        from sklearn.tree import DecisionTreeClassifier

        self._check_params()
        y = np.asarray(y).astype(int).reshape(-1)
        if len(y) != len(images):
            raise NarrobError(f"OpenHandClassifier.fit: {len(images)} images but {len(y)} labels")
        if not set(np.unique(y)) <= {0, 1} or len(np.unique(y)) < 2:
            raise NarrobError("OpenHandClassifier.fit: labels must be 0 and 1, both present")
        crops, _ = self.crops(images)
        types, coords = _all_coords(self.image_size, self.max_features)
        X = haar_features(crops, types, coords)
        boost = AdaBoostClassifier(DecisionTreeClassifier(max_depth=1), n_estimators=self.n_estimators,
                                   learning_rate=self.learning_rate, random_state=self.random_state).fit(X, y)
        stumps: list[int] = []
        thr, left, right, weights = [], [], [], []
        for tree, w in zip(boost.estimators_, boost.estimator_weights_[:len(boost.estimators_)]):
            t = tree.tree_
            if t.node_count == 1:      # a stump that could not split: a constant vote
                cls = int(tree.classes_[int(np.argmax(t.value[0, 0]))])
                stumps.append(0)
                thr.append(np.inf)
                left.append(cls)
                right.append(cls)
            else:
                stumps.append(int(t.feature[0]))
                thr.append(float(t.threshold[0]))
                left.append(int(tree.classes_[int(np.argmax(t.value[t.children_left[0], 0]))]))
                right.append(int(tree.classes_[int(np.argmax(t.value[t.children_right[0], 0]))]))
            weights.append(float(w))
        feats = np.asarray(stumps)
        self.classes_ = np.array([0, 1])
        self.stump_types_ = types[feats].astype(str)
        self.stump_coords_ = coords[feats]
        self.stump_threshold_ = np.asarray(thr)
        self.stump_left_ = np.asarray(left)
        self.stump_right_ = np.asarray(right)
        self.stump_weight_ = np.asarray(weights)
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "stump_weight_"):
            raise NarrobError("OpenHandClassifier: not trained yet (fit or load a model first)")

    def decision_function_crops(self, crops: np.ndarray) -> np.ndarray:
        """Weighted vote in [-1, 1] (positive: open hand) for cut-outs (n, s, s)."""
        self._check_fitted()
        X = haar_features(crops, self.stump_types_.astype(object), self.stump_coords_)
        vote = np.where(X <= self.stump_threshold_, self.stump_left_, self.stump_right_)  # (n, m) classes
        w = self.stump_weight_
        total = w.sum() if w.sum() > 0 else 1.0
        return ((vote == 1) * w).sum(1) / total - ((vote == 0) * w).sum(1) / total

    def decision_function(self, images) -> np.ndarray:
        """Weighted vote in [-1, 1] per image (positive: open hand; no hand found: -1)."""
        crops, found = self.crops(images)
        return np.where(found, self.decision_function_crops(crops), -1.0)

    def predict(self, images) -> np.ndarray:
        """1 for an open hand, 0 otherwise, per image."""
        return (self.decision_function(images) > 0).astype(int)

    # -- persistence ---------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> None:
        """Write the trained model as ``.npz`` (atomically; no pickled objects)."""
        self._check_fitted()
        arrays = {
            "format": np.array(_MODEL_FORMAT), "version": np.array(_MODEL_VERSION),
            "image_size": np.array(self.image_size), "band_m": np.array(float(self.band_m)),
            "upright": np.array(bool(self.upright)),
            "n_estimators": np.array(self.n_estimators),
            "max_features": np.array(-1 if self.max_features is None else self.max_features),
            "stump_types": self.stump_types_.astype("U16"), "stump_coords": _coords_to_array(self.stump_coords_),
            "stump_threshold": self.stump_threshold_, "stump_left": self.stump_left_,
            "stump_right": self.stump_right_, "stump_weight": self.stump_weight_,
        }
        try:
            with atomic_open(path, "wb", encoding=None) as handle:
                np.savez(handle, **arrays)
        except OSError as exc:
            raise NarrobError(f"hand model {path}: cannot write ({exc.strerror or exc})") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> OpenHandClassifier:
        """Read a model :meth:`save` wrote; anything else is a one-line error naming the file."""
        path = Path(path)
        try:
            loaded = np.load(path, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):
                raise ValueError("not an .npz archive")
            with loaded as z:
                data = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise NarrobError(f"hand model {path}: no such file") from None
        except IsADirectoryError:
            raise NarrobError(f"hand model {path}: is a folder, not a model file") from None
        except (OSError, ValueError, EOFError, KeyError):
            # (numpy's own message about pickles would invite loading the file unsafely)
            raise NarrobError(f"hand model {path}: not a saved hand model (an .npz that `narrob hand train` "
                              "writes)") from None
        need = ("format", "version", "image_size", "band_m", "stump_types", "stump_coords", "stump_threshold",
                "stump_left", "stump_right", "stump_weight")
        missing = [k for k in need if k not in data]
        if missing or str(data.get("format")) != _MODEL_FORMAT:
            raise NarrobError(f"hand model {path}: not a saved hand model (missing {', '.join(missing) or 'format'})")
        if int(data["version"]) != _MODEL_VERSION:
            raise NarrobError(f"hand model {path}: version {int(data['version'])} (this NarRob reads {_MODEL_VERSION})")
        m = len(data["stump_weight"])
        shapes_ok = (data["stump_types"].shape == (m,) and data["stump_coords"].shape == (m, _MAX_RECTS, 2, 2)
                     and all(data[k].shape == (m,) for k in ("stump_threshold", "stump_left", "stump_right")))
        size = int(data["image_size"])
        if not shapes_ok or m == 0 or not set(data["stump_types"].tolist()) <= set(HAAR_TYPES) \
                or not (4 <= size <= 64) or data["stump_coords"].max() >= size \
                or not np.isfinite(data["stump_weight"]).all() or not math.isfinite(float(data["band_m"])):
            raise NarrobError(f"hand model {path}: damaged (inconsistent stump arrays)")
        mf = int(data.get("max_features", np.array(-1)))
        model = cls(n_estimators=int(data.get("n_estimators", m)), image_size=size,
                    max_features=None if mf < 0 else mf, band_m=float(data["band_m"]),
                    upright=bool(data.get("upright", np.array(False))))  # older models: not turned
        model._check_params()
        model.classes_ = np.array([0, 1])
        model.stump_types_ = data["stump_types"].astype(str)
        model.stump_coords_ = _array_to_coords(data["stump_coords"])
        model.stump_threshold_ = data["stump_threshold"].astype(float)
        model.stump_left_ = data["stump_left"].astype(int)
        model.stump_right_ = data["stump_right"].astype(int)
        model.stump_weight_ = data["stump_weight"].astype(float)
        return model
