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

SCHEMES = {ETRIMS.name: ETRIMS}
