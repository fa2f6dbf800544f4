"""Class schemes: names, indices and palette colours, in one place.

``labels.png`` files hold class *indices* (uint8); colours are only for
previews. Every stage filters by index, never by colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ClassScheme:
    """A labelling scheme: class names in index order and their RGB colours."""

    name: str
    names: tuple[str, ...]
    colors: tuple[tuple[int, int, int], ...]

    def __post_init__(self) -> None:
        if len(self.names) != len(self.colors):
            raise ValueError(f"scheme {self.name}: {len(self.names)} names but {len(self.colors)} colours")

    def index(self, name: str) -> int:
        """Index of class ``name``; ValueError naming the known classes otherwise."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"scheme {self.name} has no class {name!r}; classes: {', '.join(self.names)}") from None

    @property
    def palette(self) -> np.ndarray:
        """(n, 3) uint8 colour table, row i the colour of class i."""
        return np.array(self.colors, dtype=np.uint8)

    def colorize(self, labels: np.ndarray) -> np.ndarray:
        """Class-index image (h, w) -> RGB preview (h, w, 3) uint8."""
        labels = np.asarray(labels)
        if labels.size and labels.max() >= len(self.names):
            raise ValueError(f"label {int(labels.max())} outside scheme {self.name} (0..{len(self.names) - 1})")
        return self.palette[labels]


#: eTRIMS 8-class scheme in the index order LabelMeFacade uses (it shares
#: eTRIMS' colours); index 0 is "various"/void. The synthetic campaign labels
#: with this scheme.
ETRIMS = ClassScheme(
    name="etrims",
    names=("various", "building", "car", "door", "pavement", "road", "sky", "vegetation", "window"),
    colors=(
        (0, 0, 0),
        (128, 0, 0),
        (128, 0, 128),
        (128, 128, 0),
        (128, 128, 128),
        (128, 64, 0),
        (0, 128, 128),
        (0, 128, 0),
        (0, 0, 128),
    ),
)

#: CMP Facade Database, 12 classes (label PNG values 1-12, 0 never occurs), colours of its PNG palette.
CMP = ClassScheme(
    name="cmp",
    names=(
        "unlabelled",
        "background",
        "facade",
        "window",
        "door",
        "cornice",
        "sill",
        "balcony",
        "blind",
        "deco",
        "molding",
        "pillar",
        "shop",
    ),
    colors=(
        (0, 0, 0),
        (0, 0, 170),
        (0, 0, 255),
        (0, 85, 255),
        (0, 170, 255),
        (0, 255, 255),
        (85, 255, 170),
        (170, 255, 85),
        (255, 255, 0),
        (255, 170, 0),
        (255, 85, 0),
        (255, 0, 0),
        (170, 0, 0),
    ),
)

#: RueMonge 2014 (Haussmann colour map of its labels).
RUEMONGE = ClassScheme(
    name="ruemonge",
    names=("void", "window", "wall", "balcony", "door", "roof", "sky", "shop"),
    colors=((0, 0, 0), (255, 0, 0), (255, 255, 0), (128, 0, 255), (255, 128, 0), (0, 0, 255), (128, 255, 255), (0, 255, 0)),
)

#: The classes the 3D stages need, and how each dataset's classes map onto them.
FACADE = ClassScheme(
    name="facade3d",
    names=("other", "wall", "window", "door", "sky", "ground"),
    colors=((0, 0, 0), (128, 0, 0), (0, 0, 128), (128, 128, 0), (0, 128, 128), (128, 128, 128)),
)
TO_FACADE = {
    "etrims": {"building": "wall", "window": "window", "door": "door", "sky": "sky", "road": "ground", "pavement": "ground"},
    "cmp": {
        "facade": "wall",
        "molding": "wall",
        "cornice": "wall",
        "pillar": "wall",
        "sill": "wall",
        "deco": "wall",
        "window": "window",
        "blind": "window",
        "door": "door",
    },
    "ruemonge": {"wall": "wall", "roof": "wall", "window": "window", "door": "door", "sky": "sky"},
}

#: LabelMeFacade uses eTRIMS' classes and colours (indices in README order).
SCHEMES = {ETRIMS.name: ETRIMS, "labelmefacade": ETRIMS, CMP.name: CMP, RUEMONGE.name: RUEMONGE, FACADE.name: FACADE}


def to_facade_classes(labels: np.ndarray, scheme: ClassScheme) -> np.ndarray:
    """A label image of ``scheme`` (h, w) -> the 3D stages' classes (:data:`FACADE`); unmapped classes -> other.

    Balconies, shops, cars and vegetation are "other": they are not the wall plane,
    nor an opening whose protrusion the paper measures.
    """
    table = np.zeros(len(scheme.names), dtype=np.uint8)
    mapping = TO_FACADE["etrims" if scheme is ETRIMS else scheme.name]
    for index, name in enumerate(scheme.names):
        table[index] = FACADE.index(mapping.get(name, "other"))
    labels = np.asarray(labels)
    if labels.size and labels.max() >= len(table):
        raise ValueError(f"label {int(labels.max())} outside scheme {scheme.name}")
    return table[labels]


def labels_from_colours(image: np.ndarray, scheme: ClassScheme) -> np.ndarray:
    """Colour-coded labels (h, w, 3) -> class indices (h, w) uint8 by exact palette colour;
    ValueError naming the colours that are not in the palette."""
    image = np.asarray(image)[..., :3].astype(np.int64)
    codes = (image[..., 0] << 16) | (image[..., 1] << 8) | image[..., 2]
    palette = scheme.palette.astype(np.int64)
    keys = (palette[:, 0] << 16) | (palette[:, 1] << 8) | palette[:, 2]
    order = np.argsort(keys)
    position = np.searchsorted(keys[order], codes)
    position = np.clip(position, 0, len(keys) - 1)
    known = keys[order][position] == codes
    if not known.all():
        bad = np.unique(codes[~known])[:5]
        raise ValueError(f"colours not in scheme {scheme.name}: {[(int(c >> 16) & 255, int(c >> 8) & 255, int(c) & 255) for c in bad]}")
    return order[position].astype(np.uint8)


#: How CMP and RueMonge classes map onto eTRIMS (the workflow's ``labels.png`` scheme).
#: Wall-like parts (mouldings, cornices, sills, pillars, decoration, roof) are building;
#: blinds are window; balconies and shops, which stand off the wall plane (as in
#: :data:`TO_FACADE`), and CMP's catch-all background are "various" (index 0).
TO_ETRIMS = {
    "cmp": {
        "facade": "building",
        "molding": "building",
        "cornice": "building",
        "pillar": "building",
        "sill": "building",
        "deco": "building",
        "window": "window",
        "blind": "window",
        "door": "door",
    },
    "ruemonge": {"wall": "building", "roof": "building", "window": "window", "door": "door", "sky": "sky"},
}


def scheme_table(source: ClassScheme, target: ClassScheme) -> np.ndarray:
    """Look-up table (len(source.names),) uint8: source index -> target index.

    The same scheme maps to itself; CMP and RueMonge map onto eTRIMS with
    :data:`TO_ETRIMS` (unmapped classes -> "various"); any scheme onto :data:`FACADE`
    as :func:`to_facade_classes`. ValueError for another pair.
    """
    if source.names == target.names:
        return np.arange(len(source.names), dtype=np.uint8)
    if target is FACADE:
        mapping, fallback = TO_FACADE["etrims" if source is ETRIMS else source.name], "other"
    elif target is ETRIMS and source.name in TO_ETRIMS:
        mapping, fallback = TO_ETRIMS[source.name], "various"
    else:
        raise ValueError(f"no mapping from scheme {source.name} to {target.name}")
    return np.array([target.index(mapping.get(name, fallback)) for name in source.names], dtype=np.uint8)


def to_scheme(labels: np.ndarray, source: ClassScheme, target: ClassScheme) -> np.ndarray:
    """Label image (h, w) of ``source`` -> the same image in ``target`` indices (uint8), by :func:`scheme_table`."""
    table = scheme_table(source, target)
    labels = np.asarray(labels)
    if labels.size and labels.max() >= len(table):
        raise ValueError(f"label {int(labels.max())} outside scheme {source.name} (0..{len(table) - 1})")
    return table[labels]


#: Source classes that stand for *several* eTRIMS classes: CMP's "background" is whatever is not
#: façade (sky, road, pavement, vegetation, cars, other), RueMonge's "void" is unlabelled. Training
#: scores such a pixel by the probability the network gives the whole set (a partial label), so
#: CMP's sky teaches nothing against LabelMeFacade's sky; scores leave these pixels out.
AMBIGUOUS_IN_ETRIMS = {
    "cmp": {"background": ("various", "car", "pavement", "road", "sky", "vegetation")},
    "ruemonge": {"void": ETRIMS.names},
}


def target_codes(source: ClassScheme, target: ClassScheme = ETRIMS) -> tuple[np.ndarray, np.ndarray]:
    """How labels of ``source`` become training targets in ``target``: (table, sets).

    ``table`` (len(source.names),) uint8 maps a source index to a target code; ``sets``
    (codes, len(target.names)) bool says which target classes each code allows. In eTRIMS, codes
    below ``len(ETRIMS.names)`` are the class itself and higher codes are sets of classes
    (:data:`AMBIGUOUS_IN_ETRIMS`), with the same rows for every source (one global code list); in
    any other target a code is its class (:func:`scheme_table`) and allows only that class.
    """
    if target.names != ETRIMS.names:
        return scheme_table(source, target), np.eye(len(target.names), dtype=bool)
    classes = len(ETRIMS.names)
    groups = [tuple(members) for scheme in sorted(AMBIGUOUS_IN_ETRIMS) for members in AMBIGUOUS_IN_ETRIMS[scheme].values()]
    groups = list(dict.fromkeys(groups))
    sets = np.zeros((classes + len(groups), classes), dtype=bool)
    sets[np.arange(classes), np.arange(classes)] = True
    for row, members in enumerate(groups, start=classes):
        sets[row, [ETRIMS.index(m) for m in members]] = True
    table = scheme_table(source, ETRIMS).copy()
    for name, members in AMBIGUOUS_IN_ETRIMS.get(source.name, {}).items():
        table[source.index(name)] = classes + groups.index(tuple(members))
    return table, sets


def to_codes(labels: np.ndarray, source: ClassScheme, target: ClassScheme = ETRIMS) -> np.ndarray:
    """A label image (h, w) of ``source`` as training target codes of ``target`` (:func:`target_codes`)."""
    table = target_codes(source, target)[0]
    labels = np.asarray(labels)
    if labels.size and labels.max() >= len(table):
        raise ValueError(f"label {int(labels.max())} outside scheme {source.name} (0..{len(table) - 1})")
    return table[labels]
