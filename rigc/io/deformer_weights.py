"""Maya's `deformerWeights` XML: painted skin weights in and out.

The layout is what `deformerWeights -export` writes:

    <deformerWeight>
      <headerInfo fileName="..." worldMatrix="..."/>            optional
      <shape name="bodyShape" group="0" stride="3" size="V" max="V">   optional
        <point index="0" value="x y z"/> ...
      </shape>
      <weights deformer="skinCluster1" source="joint1" shape="bodyShape"
               layer="0" defaultValue="0.000" size="n" max="m">  one per influence
        <point index="i" value="w"/> ...                          sparse
      </weights>
      <bindPreMatrices .../>                                      optional, ignored
    </deformerWeight>

A vertex with no `<point>` in a `<weights>` element has that element's
`defaultValue`. The vertex count is the shape's `size`, or without a shape
the largest index + 1. rigc reads one layer of one deformer; several are an
error, as is an influence listed twice.

The file is parsed by defusedxml with DTDs refused, so an entity bomb or an
external entity never expands; every error names the file, line and column
of the element at fault (SpecError, exit 2).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError


@dataclass(frozen=True, eq=False)
class DeformerWeights:
    """One deformer's weights: dense (V, J) float64, column j for `influences[j]`."""

    deformer: str
    shape: str
    influences: tuple[str, ...]
    weights: np.ndarray  # (V, J) float64, as written (not normalised)
    points: np.ndarray | None = None  # (V, 3) the shape's points, if the file has them
    # where each influence's <weights> element is, and the element fixing the vertex
    # count ("shape" or the largest <point>): for errors found later, against the spec
    marks: dict[str, Mark] = field(default_factory=dict)
    count_mark: Mark | None = None

    @property
    def vertex_count(self) -> int:
        return len(self.weights)


class _Positions(ET.TreeBuilder):
    """A tree builder that remembers each element's line and column (1-based)."""

    def __init__(self, shown: str):
        super().__init__()
        self.shown = shown
        self.parser = None
        self.marks: dict[ET.Element, Mark] = {}

    def start(self, tag, attrs):
        element = super().start(tag, attrs)
        expat = self.parser.parser
        self.marks[element] = Mark(self.shown, expat.CurrentLineNumber,
                                   expat.CurrentColumnNumber + 1)
        return element


def read_xml(path: Path, shown: str, mark: Mark) -> DeformerWeights:
    """Parse a deformerWeights file; `mark` locates errors about the file as a whole."""
    from defusedxml import DefusedXmlException
    from defusedxml.ElementTree import DefusedXMLParser

    builder = _Positions(shown)
    parser = DefusedXMLParser(target=builder, forbid_dtd=True)
    builder.parser = parser
    try:
        parser.feed(Path(path).read_bytes())
        root = parser.close()
    except FileNotFoundError:
        raise SpecError(f"file '{shown}' not found", mark) from None
    except IsADirectoryError:
        raise SpecError(f"'{shown}' is a folder, not a deformerWeights file", mark) from None
    except DefusedXmlException as exc:
        expat = parser.parser
        raise SpecError(f"the file declares a DTD or entities, which rigc refuses in a "
                        f"weights file ({type(exc).__name__})",
                        Mark(shown, expat.CurrentLineNumber, expat.CurrentColumnNumber + 1)
                        ) from None
    except ET.ParseError as exc:
        line, col = exc.position
        raise SpecError(f"the file is not well-formed XML ({exc})",
                        Mark(shown, line, col + 1)) from None
    except OSError as exc:
        raise SpecError(f"cannot read '{shown}' ({exc.strerror or exc})", mark) from None
    return _Reader(builder.marks).document(root)


@dataclass
class _Reader:
    marks: dict[ET.Element, Mark]

    def at(self, element: ET.Element) -> Mark:
        return self.marks[element]

    def document(self, root: ET.Element) -> DeformerWeights:
        if root.tag != "deformerWeight":
            raise SpecError(f"a deformerWeights file has a <deformerWeight> root, not "
                            f"<{root.tag}>", self.at(root))
        shapes = root.findall("shape")
        if len(shapes) > 1:
            raise SpecError("the file holds several shapes; export one mesh's weights",
                            self.at(shapes[1]))
        layers = root.findall("weights")
        if not layers:
            raise SpecError("the file has no <weights> element", self.at(root))
        self._one_of(layers, "layer", "0", "layers",
                     "rigc reads one layer of weights; export the layer you want alone")
        deformer = self._one_of(layers, "deformer", "", "deformers",
                                "a skin cluster reads one deformer's weights")
        shape = shapes[0] if shapes else None
        points, count, count_mark = None, None, None
        if shape is not None:
            count = self.integer(shape, "size")
            count_mark = self.at(shape)
            points = self.shape_points(shape, count)
        columns, marks, names = [], {}, []
        for element in layers:
            source = self.text(element, "source")
            if source in marks:
                raise SpecError(f"influence '{source}' has two <weights> elements",
                                self.at(element))
            marks[source] = self.at(element)
            names.append(source)
            columns.append(self.sparse(element))
        if count is None:
            largest = [(c[0].max(), m) for c, m in zip(columns, marks.values()) if c[0].size]
            if not largest:
                raise SpecError("the file has no <shape> and no weighted point, so it gives "
                                "no vertex count", self.at(root))
            top, count_mark = max(largest, key=lambda x: x[0])
            count = int(top) + 1
        dense = np.empty((count, len(columns)))
        for j, ((index, value, default), element) in enumerate(zip(columns, layers)):
            if index.size and index.max() >= count:
                raise SpecError(f"point index {int(index.max())} is beyond the shape's "
                                f"{count} vertices", self.at(element))
            dense[:, j] = default
            dense[index, j] = value
        return DeformerWeights(deformer=deformer, shape=(shape.get("name", "") if shape is not
                                                         None else layers[0].get("shape", "")),
                               influences=tuple(names), weights=dense, points=points,
                               marks=marks, count_mark=count_mark)

    def _one_of(self, layers, attribute: str, default: str, plural: str, why: str) -> str:
        seen: dict[str, ET.Element] = {}
        for element in layers:
            seen.setdefault(element.get(attribute, default), element)
        if len(seen) > 1:
            (a, _), (b, second) = list(seen.items())[:2]
            raise SpecError(f"the file holds {len(seen)} {plural} ('{a}' and '{b}'): {why}",
                            self.at(second))
        return next(iter(seen))

    def sparse(self, element: ET.Element) -> tuple[np.ndarray, np.ndarray, float]:
        """(indices (n,), values (n,), defaultValue) of one <weights> element."""
        default = self._weight(element, "defaultValue", 0.0)
        index, value, seen = [], [], set()
        for point in element.findall("point"):
            i = self.integer(point, "index")
            if i in seen:
                raise SpecError(f"point index {i} appears twice", self.at(point))
            seen.add(i)
            index.append(i)
            value.append(self._weight(point, "value"))
        return np.array(index, dtype=np.int64), np.array(value, dtype=np.float64), default

    def _weight(self, element: ET.Element, name: str, default: float | None = None) -> float:
        value = self.number(element, name, default)
        if value < 0:
            raise SpecError(f"skin weight {name} {value:g} is negative", self.at(element))
        return value

    def shape_points(self, shape: ET.Element, count: int) -> np.ndarray | None:
        """(V, 3) positions, or None when the shape lists none (or not all)."""
        found = shape.findall("point")
        if len(found) != count:
            return None
        points = np.zeros((count, 3))
        for point in found:
            i = self.integer(point, "index")
            words = point.get("value", "").split()
            if not 0 <= i < count or len(words) < 3:
                return None
            points[i] = [self._float(w, point, "value") for w in words[:3]]
        return points

    def text(self, element: ET.Element, name: str) -> str:
        value = element.get(name)
        if not value:
            raise SpecError(f"<{element.tag}> has no '{name}' attribute", self.at(element))
        return value

    def integer(self, element: ET.Element, name: str) -> int:
        word = self.text(element, name)
        try:
            value = int(word)
        except ValueError:
            raise SpecError(f"<{element.tag}> {name} '{word}' is not a whole number",
                            self.at(element)) from None
        if value < 0:
            raise SpecError(f"<{element.tag}> {name} {value} is negative", self.at(element))
        return value

    def number(self, element: ET.Element, name: str, default: float | None = None) -> float:
        word = element.get(name)
        if word is None and default is not None:
            return default
        return self._float(self.text(element, name), element, name)

    def _float(self, word: str, element: ET.Element, name: str) -> float:
        try:
            value = float(word)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise SpecError(f"<{element.tag}> {name} '{word}' is not a finite number",
                            self.at(element))
        return value


def to_xml(weights: DeformerWeights, file_name: str) -> bytes:
    """The file Maya's `deformerWeights -import` reads: sparse, 0 by default, exact floats.

    Zero weights are left out (defaultValue 0); values are written with
    Python's shortest round-trip repr, so reading back gives the same float64.
    """
    root = ET.Element("deformerWeight")
    ET.SubElement(root, "headerInfo", fileName=file_name,
                  worldMatrix=" ".join(repr(float(x)) for x in np.eye(4).ravel()))
    count = weights.vertex_count
    shape = ET.SubElement(root, "shape", name=weights.shape, group="0", stride="3",
                          size=str(count), max=str(count))
    if weights.points is not None:
        for i, p in enumerate(weights.points):
            ET.SubElement(shape, "point", index=str(i),
                          value=" ".join(repr(float(x)) for x in p))
    for j, source in enumerate(weights.influences):
        nonzero = np.flatnonzero(weights.weights[:, j])
        element = ET.SubElement(root, "weights", deformer=weights.deformer, source=source,
                                shape=weights.shape, layer="0", defaultValue="0.000",
                                size=str(nonzero.size),
                                max=str(int(nonzero.max()) if nonzero.size else 0))
        for i in nonzero:
            ET.SubElement(element, "point", index=str(int(i)),
                          value=repr(float(weights.weights[i, j])))
    ET.indent(root)
    text = ET.tostring(root, encoding="unicode")
    return ('<?xml version="1.0"?>\n' + text + "\n").encode("utf-8")
