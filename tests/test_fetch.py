"""facade3d fetch-data: download (file:// here), unpack, verify against the manifest, all or nothing."""

import hashlib
import zipfile
from pathlib import Path

import pytest

from facade3d.cli import main
from facade3d.errors import InputError
from facade3d.fetch import SOURCES, fetch, read_sources, verify_folder

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def make_dataset(root: Path) -> tuple[Path, dict[str, bytes]]:
    """A two-file dataset, its manifest and a sources file naming it; returns (sources file, files)."""
    files = {"base/a.jpg": b"photo a", "base/a.png": b"labels a"}
    manifest = root / "toy.sha256"
    manifest.write_text("".join(f"{hashlib.sha256(b).hexdigest()}  {name}\n" for name, b in files.items()))
    sources = root / "sources.yaml"
    sources.write_text(f"toy:\n  folder: toy_facades\n  url: file://{root}/toy.zip\n  manifest: toy.sha256\n  licence: test\n")
    return sources, files


def write_zip(path: Path, files: dict[str, bytes], top: str = "toy-master/") -> None:
    with zipfile.ZipFile(path, "w") as bundle:
        for name, content in files.items():
            bundle.writestr(top + name, content)


def test_fetch_unpacks_verifies_and_then_finds_it_present(tmp_path, capsys):
    sources, files = make_dataset(tmp_path)
    write_zip(tmp_path / "toy.zip", {**files, "extra.txt": b"more"})
    root = tmp_path / "data"
    assert main(["fetch-data", "--data-root", str(root), "--sources", str(sources)]) == 0
    assert "toy: fetched" in capsys.readouterr().out
    assert (root / "toy_facades/base/a.jpg").read_bytes() == b"photo a" and (root / "toy_facades/extra.txt").is_file()
    assert [p.name for p in root.iterdir()] == ["toy_facades"]  # no temporary left behind
    done = fetch(read_sources(sources)["toy"], root)
    assert done["status"] == "present" and done["files"] == 2


@pytest.mark.parametrize(
    "damage, message",
    [
        ("corrupt", "do not match toy.sha256: base/a.png has another sha256"),
        ("missing", "base/a.png missing"),
        ("not_zip", "not a zip archive"),
        ("escape", "points outside the dataset folder"),
    ],
)
def test_a_bad_archive_leaves_nothing_in_data_root(tmp_path, damage, message):
    sources, files = make_dataset(tmp_path)
    if damage == "corrupt":
        write_zip(tmp_path / "toy.zip", {**files, "base/a.png": b"other"})
    elif damage == "missing":
        write_zip(tmp_path / "toy.zip", {"base/a.jpg": files["base/a.jpg"]})
    elif damage == "not_zip":
        (tmp_path / "toy.zip").write_bytes(b"<html>not found</html>")
    else:
        write_zip(tmp_path / "toy.zip", {**files, "../../evil.txt": b"x"}, top="")
    root = tmp_path / "data"
    with pytest.raises(InputError, match=message):
        fetch(read_sources(sources)["toy"], root)
    assert list(root.iterdir()) == [] and not (tmp_path / "evil.txt").exists()


def test_an_existing_folder_that_differs_is_never_written_over(tmp_path):
    sources, files = make_dataset(tmp_path)
    write_zip(tmp_path / "toy.zip", files)
    mine = tmp_path / "data" / "toy_facades" / "base"
    mine.mkdir(parents=True)
    (mine / "a.jpg").write_bytes(b"my own edit")
    with pytest.raises(InputError, match="exists but does not match toy.sha256"):
        fetch(read_sources(sources)["toy"], tmp_path / "data")
    assert (mine / "a.jpg").read_bytes() == b"my own edit"


def test_failed_download_and_unknown_dataset_are_named(tmp_path, capsys):
    sources, _ = make_dataset(tmp_path)
    with pytest.raises(InputError, match="download failed"):
        fetch(read_sources(sources)["toy"], tmp_path / "data", url=f"file://{tmp_path}/absent.zip")
    assert main(["fetch-data", "--data-root", str(tmp_path / "data"), "--sources", str(sources), "--dataset", "nope"]) != 0
    assert "no dataset nope; known: toy" in capsys.readouterr().err


@pytest.mark.skipif(not DATA.is_dir(), reason=f"{DATA} not present")
def test_the_shipped_manifests_describe_the_real_datasets():
    for source in read_sources(SOURCES).values():
        assert verify_folder(DATA / source.folder, source.expected()) == [], source.name
