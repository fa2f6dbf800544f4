"""Fetching the public labelled façade datasets into ``data_root``, verified file by file.

Only on request (``facade3d fetch-data``): nothing downloads on its own. Each dataset of
``resources/data/sources.yaml`` is downloaded (any URL urllib opens, ``file://`` included),
unpacked beside its destination, checked against its manifest (every listed file present with
its sha256), and only then moved into place; a failure leaves nothing half-written, and an
existing folder is verified, never written over.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
import urllib.request
import zipfile
from dataclasses import dataclass
from os import PathLike
from pathlib import Path, PurePosixPath

import yaml

from .errors import InputError
from .exchange import sha256_file

log = logging.getLogger(__name__)

SOURCES = Path(__file__).resolve().parents[2] / "resources" / "data" / "sources.yaml"


@dataclass(frozen=True)
class DataSource:
    name: str
    folder: str
    url: str
    manifest: Path
    licence: str = ""

    def expected(self) -> dict[str, str]:
        """{relative path: sha256} of the manifest."""
        lines = [line.split(maxsplit=1) for line in self.manifest.read_text().splitlines() if line.strip()]
        return {path.strip(): digest for digest, path in lines}


def read_sources(path: str | PathLike[str] = SOURCES) -> dict[str, DataSource]:
    """The datasets of a sources file (see ``resources/data/sources.yaml``); manifests relative to it."""
    path = Path(path)
    try:
        entries = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(path, f"cannot read the data sources ({exc})") from None
    sources = {}
    for name, entry in (entries or {}).items():
        missing = [key for key in ("folder", "url", "manifest") if key not in entry]
        if missing:
            raise InputError(path, f"{name} lacks {', '.join(missing)}")
        sources[name] = DataSource(name, entry["folder"], entry["url"], path.parent / entry["manifest"], entry.get("licence", ""))
    return sources


def verify_folder(folder: Path, expected: dict[str, str]) -> list[str]:
    """Problems of ``folder`` against a manifest: files missing or with another sha256 (empty = verified)."""
    problems = []
    for relative, digest in expected.items():
        file = folder / relative
        if not file.is_file():
            problems.append(f"{relative} missing")
        elif sha256_file(file) != digest:
            problems.append(f"{relative} has another sha256 than the manifest's")
    return problems


def _archive_root(names: list[str], expected: dict[str, str]) -> str:
    """The folder prefix inside the archive (``""`` or ``"name/"``, up to 3 levels) that the manifest's
    paths are relative to: the one under which most of them are found."""
    prefixes = {""}
    for name in names:
        parts = PurePosixPath(name).parts[:-1]
        prefixes.update("/".join(parts[:k]) + "/" for k in range(1, min(3, len(parts)) + 1))

    def hits(prefix: str) -> int:
        return sum(1 for n in names if n.startswith(prefix) and n[len(prefix) :] in expected)

    return max(sorted(prefixes), key=hits)


def fetch(source: DataSource, data_root: str | PathLike[str], url: str | None = None) -> dict:
    """Download, unpack and verify one dataset into ``data_root/source.folder``; returns what was done.

    ``{"dataset", "folder", "status": "fetched" | "present", "files", "unlisted"}``; InputError
    naming the archive or the folder when a download fails, the archive is not a zip, or a file
    is missing or differs from the manifest (nothing is left in ``data_root`` then).
    """
    data_root = Path(data_root)
    target = data_root / source.folder
    expected = source.expected()
    if target.exists():
        problems = verify_folder(target, expected)
        if problems:
            raise InputError(
                target,
                f"exists but does not match {source.manifest.name} ({len(problems)} problems, e.g. {problems[0]}); "
                "it is left as it is: move it away to fetch afresh",
            )
        return {"dataset": source.name, "folder": str(target), "status": "present", "files": len(expected), "unlisted": None}
    data_root.mkdir(parents=True, exist_ok=True)
    url = url or source.url
    with tempfile.TemporaryDirectory(prefix=f".fetch-{source.name}-", dir=data_root) as work:
        archive = Path(work, "archive.zip")
        log.info("downloading %s", url)
        try:
            with urllib.request.urlopen(url) as response, open(archive, "wb") as out:
                shutil.copyfileobj(response, out)
        except (OSError, ValueError) as exc:
            raise InputError(url, f"download failed ({exc})") from None
        try:
            with zipfile.ZipFile(archive) as bundle:
                names = [n for n in bundle.namelist() if not n.endswith("/")]
                prefix = _archive_root(names, expected)
                unpacked = Path(work, "unpacked")
                for name in names:
                    if not name.startswith(prefix):
                        continue
                    relative = PurePosixPath(name[len(prefix) :])
                    if relative.is_absolute() or ".." in relative.parts:
                        raise InputError(url, f"archive member {name!r} points outside the dataset folder")
                    destination = unpacked / relative
                    destination.parent.mkdir(parents=True, exist_ok=True)
                    with bundle.open(name) as member, open(destination, "wb") as out:
                        shutil.copyfileobj(member, out)
        except zipfile.BadZipFile:
            raise InputError(url, "not a zip archive (or a truncated download)") from None
        problems = verify_folder(unpacked, expected)
        if problems:
            raise InputError(url, f"{len(problems)} file(s) do not match {source.manifest.name}: {'; '.join(problems[:3])}")
        unlisted = sum(1 for p in unpacked.rglob("*") if p.is_file()) - len(expected)
        unpacked.rename(target)
    return {"dataset": source.name, "folder": str(target), "status": "fetched", "files": len(expected), "unlisted": unlisted}
