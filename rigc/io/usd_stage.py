"""Opening a USD file for import, and finding its one UsdSkel Skeleton (usd-core).

Every layer the file composes (sublayers, references, payloads) is checked
before USD composes it: a regular file (a layer linked to /dev/zero would
be read forever), at most MAX_USD_BYTES, inside the file's folder unless
`allow_outside`. A stage with no Skeleton or several, or with a skinned prim
that is not a Mesh, is refused naming the prims. Also the matrix helpers the
USD importer's modules share (USD's row-vector matrices, unit changes).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError

MAX_USD_BYTES = 2 << 30  # a USD file, and each layer it composes


def np44(m) -> np.ndarray:
    """Gf.Matrix4d (row vectors) -> (4, 4) column-vector matrix."""
    return np.array(m, dtype=np.float64).reshape(4, 4).T


def scaled(m: np.ndarray, k: float) -> np.ndarray:
    """A (..., 4, 4) affine matrix with its translation scaled by k (a change of units)."""
    out = np.array(m, dtype=np.float64)
    out[..., :3, 3] *= k
    return out


def _checked_file(path: Path, where: Mark, what: str) -> None:
    try:
        st = os.stat(path)
    except OSError:
        raise SpecError(f"{what} '{path}' not found", where) from None
    if not stat.S_ISREG(st.st_mode):
        raise SpecError(f"{what} '{path}' is not a regular file", where)
    if st.st_size > MAX_USD_BYTES:
        raise SpecError(f"{what} '{path}' is {st.st_size} bytes; rigc reads at most "
                        f"{MAX_USD_BYTES}", where)


def open_stage(path: Path, allow_outside: bool = False):
    """Usd.Stage of `path`, after checking every layer it composes is a regular file inside
    its folder (unless `allow_outside`), layer by layer before USD composes them."""
    from pxr import Sdf, Usd

    where = Mark(str(path))
    _checked_file(path, where, "USD file")
    root = path.parent.resolve()
    todo, seen = [path.resolve()], set()
    with usd_read_errors(path):
        while todo:
            file = todo.pop()
            if file in seen:
                continue
            seen.add(file)
            layer = Sdf.Layer.FindOrOpen(str(file))
            if layer is None:
                raise SpecError(f"'{file}' is not a readable USD layer", where)
            for asset in layer.GetCompositionAssetDependencies():
                _checked_file(file.parent / asset, where, f"layer '{asset}'")
                dep = (file.parent / asset).resolve()
                if not allow_outside and root not in dep.parents:
                    raise SpecError(f"'{path}': layer '{asset}' (composed by '{file.name}') "
                                    "lies outside the USD file's folder (rigc import "
                                    "--allow-outside reads it anyway)", where)
                todo.append(dep)
        stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise SpecError(f"'{path}' is not a readable USD file", where)
    return stage


def usd_error_text(exc) -> str:
    """What USD's parser said, as text. pxr converts each message from UTF-8 when it is
    read, and a message quoting the file's bytes that are not UTF-8 (a damaged .usda) fails
    to convert: that message is then named by where USD raised it."""
    try:
        return str(exc).strip()
    except UnicodeDecodeError:
        texts = []
        for error in exc.args:
            try:
                texts.append(str(error.commentary).strip())
            except UnicodeDecodeError:
                texts.append("an error quoting bytes that are not UTF-8, from "
                             f"{Path(str(error.sourceFileName)).name}")
        return "; ".join(texts)


@contextmanager
def usd_read_errors(path: Path) -> Iterator[None]:
    """USD reads a binary (crate) file's values lazily, when each is asked for: an error it
    raises then (a damaged file) becomes the same located SpecError as one at opening."""
    from pxr import Tf

    try:
        yield
    except Tf.ErrorException as exc:
        raise SpecError(f"'{path}' is not a readable USD file ({usd_error_text(exc)})",
                        Mark(str(path))) from None


def find_skeleton(stage, where: Mark):
    from pxr import Usd, UsdGeom, UsdSkel

    skels = [p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if p.IsA(UsdSkel.Skeleton)]
    if not skels:
        raise SpecError(f"'{where.file}' has no UsdSkel Skeleton prim", where)
    if len(skels) > 1:
        paths = ", ".join(str(p.GetPath()) for p in skels)
        raise SpecError(f"'{where.file}' has {len(skels)} Skeletons ({paths}); rigc imports "
                        "one skeleton per spec", where)
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.HasAPI(UsdSkel.BindingAPI) and not prim.IsA(UsdGeom.Mesh) \
                and not prim.IsA(UsdSkel.Skeleton) and UsdSkel.BindingAPI(prim) \
                .GetJointIndicesAttr().HasAuthoredValue():
            raise SpecError(f"'{where.file}': prim {prim.GetPath()} is a skinned "
                            f"{prim.GetTypeName() or 'typeless prim'}; rigc imports skinned "
                            "Meshes only", where)
    return UsdSkel.Skeleton(skels[0])
