"""``keqa data fetch`` against a mirror of the upstream hosts, served on 127.0.0.1.

No test can reach GitHub or PyPI, so the mirror is rebuilt at test time FROM the real files in
../shared/data, by undoing each conversion that the data's SOURCE.md describes: the aloof raw ConceptNet
5.6 API responses and the GitHub archive holding them from the flattened TSV, the rearrangement pickles
from their JSON, a procthor wheel holding procthor/databases/... from the procthor_* and iTHOR files, and
the ALFRED and rearrangement constants as Python sources. Fetching from it runs every real converter, and
each file it makes must be the shared file again: the same bytes, or the same canonical JSON where the
registry pins that, and the registry's pinned checksum. The hand-made files come from a second mirror
laid out like the data folder.
"""

from __future__ import annotations

import collections
import dataclasses
import gzip
import io
import json
import os
import pickle
import re
import shutil
import socket
import subprocess
import sys
import tarfile
import threading
import urllib.parse
import zipfile
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from keqa.data import fetch, sources
from keqa.errors import KeqaError

# The real data, wherever keqa finds it (../shared/data, or KEQA_DATA_DIR in CI).
SHARED = sources.data_file("conceptnet/thor_type_aliases.tsv").parents[1]
HAND_MADE = {"conceptnet/thor_type_aliases.tsv", "conceptnet/coverage_by_type.tsv",
             "ai2thor/ai2thor_receptacle_restrictions.json", "ai2thor/ithor_object_types_summary.json"}
# The upstream constants that are sets (or dicts of sets) in the real Python sources.
SET_CONSTANTS = {"OBJECT_TYPES_TO_NOT_MOVE", "RECEPTACLES"}
DICT_OF_SET_CONSTANTS = {"VAL_RECEPTACLE_OBJECTS", "VAL_ACTION_OBJECTS"}


def host_path(url: str) -> str:
    parts = urllib.parse.urlsplit(url)
    return f"{parts.netloc}{parts.path}"


def shared_json(relative: str):
    path = SHARED / relative
    with (gzip.open(path, "rb") if relative.endswith(".gz") else open(path, "rb")) as f:
        return json.load(f)


# ------------------------------------------------------------------------ rebuilding the upstreams

def build_aloof_archive(entry: fetch.Entry, url: str, out: Path) -> int:
    """The GitHub archive of damengde/aloof, with one raw API response per query file the TSV names.

    Returns how many edges were also put in a later query file: the real responses overlap (43,758
    responses, 41,848 edges), and the converter must keep each edge once, with its first file.
    """
    lines = (SHARED / entry.path).read_text(encoding="utf-8").splitlines()
    header = lines[0].split("\t")
    assert tuple(header) == fetch.ALOOF_COLUMNS
    rows = [dict(zip(header, line.split("\t"), strict=True)) for line in lines[1:]]
    files: dict[str, list[dict]] = collections.defaultdict(list)
    for row in rows:
        files[row["query_file"]].append(row)
    first_page = {}  # (object, relation) -> its first query file, e.g. ("bed", "AtLocation") -> bed_AtLocation_0.json
    for name in sorted(files):
        obj, rel, _ = re.fullmatch(r"(.+)_([A-Za-z]+)_(\d+)\.json", name).groups()
        first_page.setdefault((obj, rel), name)
    duplicates = 0
    for row in rows:  # an edge between two queried objects is in the other object's response too
        rel = row["rel"].rsplit("/", 1)[1]
        for node in (row["start"], row["end"]):
            other = first_page.get((node.split("/")[3], rel))
            if other and other > row["query_file"] and row not in files[other]:
                files[other].append(row)
                duplicates += 1

    def node(uri: str, label: str) -> dict:
        return {"@id": uri, "@type": "Node", "label": label, "language": uri.split("/")[2],
                "term": "/".join(uri.split("/")[:4])}

    def text(value: str) -> str:
        # A text with two spaces may have held a newline that the flattening turned into a space.
        return value.replace("  ", " \n", 1)

    def edge(row: dict) -> dict:
        return {"@id": row["edge_id"], "@type": "Edge", "dataset": row["dataset"],
                "end": node(row["end"], text(row["end_label"])), "license": row["license"],
                "rel": {"@id": row["rel"], "@type": "Relation", "label": row["rel"].rsplit("/", 1)[1]},
                "sources": [{"@id": s, "@type": "Source"} for s in row["sources"].split("|")],
                "start": node(row["start"], text(row["start_label"])),
                "surfaceText": text(row["surface_text"]) or None, "weight": float(row["weight"])}

    top = f"aloof-{url.rsplit('/', 1)[1]}"
    raw_dir = entry.options["raw_dir"]
    with tarfile.open(out, "w:gz", compresslevel=1, format=tarfile.PAX_FORMAT,
                      pax_headers={"comment": url.rsplit("/", 1)[1]}) as tar:
        def add(name: str, data: bytes) -> None:
            info = tarfile.TarInfo(f"{top}/{name}")
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))

        add("README.md", b"# aloof\n")
        add("resource/seeds/objects_house.json", (SHARED / "conceptnet/aloof/objects_house.json").read_bytes())
        for name, members in files.items():
            obj, rel = re.fullmatch(r"(.+)_([A-Za-z]+)_\d+\.json", name).groups()
            response = {"@context": ["http://api.conceptnet.io/ld/conceptnet5.6/context.ld.json"],
                        "@id": f"/query?node=/c/en/{obj}&rel=/r/{rel}",
                        "edges": [edge(r) for r in sorted(members, key=lambda r: r["edge_id"])]}
            add(f"{raw_dir}/{name}", json.dumps(response).encode("utf-8"))
    return duplicates


def build_rearrange_pickle(entry: fetch.Entry, url: str, out: Path) -> None:
    # Tuples as well as lists, as pickles can hold; the JSON has lists again.
    episodes = {scene: tuple(runs) for scene, runs in shared_json(entry.path).items()}
    out.write_bytes(gzip.compress(pickle.dumps(episodes, protocol=4), compresslevel=1))


def build_procthor_wheel(out: Path) -> None:
    scenes = shared_json("ai2thor/ithor_scene_metadata.json.gz")
    by_room = {room: [scenes[f"FloorPlan{base + i + 1}"] for i in range(30)] for room, base in fetch.ITHOR_ROOM_BASES}
    # RoboTHOR's 75 scenes are not in the shared data; one real iTHOR scene stands in under that key, so that
    # the converter's dropping it is exercised. The real file lists its keys alphabetically.
    metadata = {room: by_room[room] for room in sorted(by_room)} | {"robothor": [scenes["FloorPlan1"]]}
    databases = "procthor/databases"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as wheel:
        wheel.writestr("procthor/__init__.py", "")
        wheel.writestr(f"{databases}/ai2thor-object-metadata.json", json.dumps(metadata))
        wheel.writestr(f"{databases}/placement-annotations.json",
                       (SHARED / "ai2thor/procthor_placement_annotations.json").read_bytes())
        wheel.writestr(f"{databases}/receptacles.json", (SHARED / "ai2thor/procthor_receptacles.json").read_bytes())
        wheel.writestr(f"{databases}/asset-database.json",
                       gzip.decompress((SHARED / "ai2thor/procthor_asset_database.json.gz").read_bytes()))
        wheel.writestr("procthor-0.0.1.dev2.dist-info/METADATA", "Name: procthor\nVersion: 0.0.1.dev2\n")


def python_source(entry: fetch.Entry, index: int) -> str:
    """Download ``index`` of a python_constants entry, as Python source that holds the JSON's values."""
    values = shared_json(entry.path)
    lines = ["import os", "from pathlib import Path", "",
             'DATA_DIR = os.path.join(os.path.dirname(Path(__file__)), "..", "data")']
    for key, i, name, how in entry.options["fields"]:
        if i != index:
            continue
        value = values[key]
        if how == "ranges" and isinstance(value, dict):
            items = ", ".join(f"{k!r}: range({a}, {b + 1})" for k, (a, b) in value.items())
            lines.append(f"{name} = {{{items}}}")
        elif how == "ranges":
            lines.append(f"{name} = list(range({value[0][0]}, {value[0][1] + 1}))")
            lines += [f"{name}.extend(list(range({a}, {b + 1})))" for a, b in value[1:]]
        elif name in SET_CONSTANTS:
            lines.append(f"{name} = {set(value)!r}")
        elif isinstance(value, dict):
            # The upstream dicts are in no order (the converter sorts them) and may hold sets.
            members = {k: set(v) if name in DICT_OF_SET_CONSTANTS else v for k, v in reversed(value.items())}
            lines.append(f"{name} = {members!r}")
        else:
            lines.append(f"{name} = {value!r}")
        lines.append(f"{name}_COUNT = len({name})")  # code around the constants is not evaluated
    if entry.path == "ai2thor/alfred_object_constants.json":
        # As ALFRED's gen/constants.py does after the literal, which is what the JSON holds.
        lines += ["VAL_RECEPTACLE_OBJECTS['DiningTable'] = VAL_RECEPTACLE_OBJECTS['TableTop']",
                  "del VAL_RECEPTACLE_OBJECTS['TableTop']"]
    return "\n".join(lines) + "\n"


def build_upstream(root: Path) -> dict:
    """Every download of the registry under root/HOST/PATH. Returns what a test needs to know of it."""
    facts = {}
    for entry in fetch.REGISTRY:
        for index, download in enumerate(entry.downloads):
            out = root / host_path(download.url)
            if out.exists():  # the wheel serves several files
                continue
            out.parent.mkdir(parents=True, exist_ok=True)
            if entry.convert == "copy":
                shutil.copyfile(SHARED / entry.path, out)
            elif entry.convert == "aloof_edges":
                facts["aloof_duplicates"] = build_aloof_archive(entry, download.url, out)
            elif entry.convert == "rearrange_pickle":
                build_rearrange_pickle(entry, download.url, out)
            elif entry.convert in ("ithor_metadata", "wheel_member"):
                build_procthor_wheel(out)
                facts["wheel_sha256"] = fetch.file_checksum(out, "bytes")
            elif entry.convert == "python_constants":
                out.write_text(python_source(entry, index), encoding="utf-8")
            else:
                raise AssertionError(f"no rebuild for converter {entry.convert}")
    return facts


def with_wheel_sha256(sha256: str) -> tuple[fetch.Entry, ...]:
    """The registry, but expecting the rebuilt wheel: its hash cannot be the one PyPI publishes."""
    return tuple(dataclasses.replace(e, downloads=tuple(dataclasses.replace(d, sha256=sha256) if d.sha256 else d
                                                        for d in e.downloads))
                 for e in fetch.REGISTRY)


# ------------------------------------------------------------------------ fixtures

class QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, format, *args):
        pass


@pytest.fixture(scope="module")
def mirror(tmp_path_factory):
    """An HTTP server on 127.0.0.1 holding upstream/HOST/PATH, data/ (the hand-made files) and broken copies."""
    root = tmp_path_factory.mktemp("mirror")
    facts = build_upstream(root / "upstream")
    for relative in HAND_MADE:
        (root / "data" / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(SHARED / relative, root / "data" / relative)
    corrupt = root / "corrupt-data/conceptnet/thor_type_aliases.tsv"
    corrupt.parent.mkdir(parents=True)
    corrupt.write_bytes((SHARED / "conceptnet/thor_type_aliases.tsv").read_bytes().replace(b"Fridge", b"Fridgf"))
    # A rearrangement pickle that asks for a class: the restricted unpickler must refuse it.
    val = next(e for e in fetch.REGISTRY if e.path == "ai2thor/rearrange2022_val.json.gz")
    evil = root / "evil-upstream" / host_path(val.downloads[0].url)
    evil.parent.mkdir(parents=True)
    evil.write_bytes(gzip.compress(pickle.dumps(collections.OrderedDict(FloorPlan21=[]))))

    server = ThreadingHTTPServer(("127.0.0.1", 0), partial(QuietHandler, directory=str(root)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{server.server_port}"
    yield {"upstream": f"{base}/upstream", "data": f"{base}/data", "corrupt": f"{base}/corrupt-data",
           "evil": f"{base}/evil-upstream", **facts}
    server.shutdown()
    server.server_close()


@pytest.fixture(scope="module")
def fetched(mirror, tmp_path_factory):
    dest = tmp_path_factory.mktemp("fetched")
    report = fetch.fetch(dest, mirror=mirror["data"], upstream_mirror=mirror["upstream"], progress=False,
                         registry=with_wheel_sha256(mirror["wheel_sha256"]))
    return dest, report


def files_under(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()]


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def keqa(*args: str, tmp_path: Path) -> subprocess.CompletedProcess:
    env = os.environ | {"KEQA_HOME": str(tmp_path / "home"), "KEQA_CACHE_DIR": str(tmp_path / "cache")}
    return subprocess.run([sys.executable, "-m", "keqa", *args], capture_output=True, text=True, env=env,
                          timeout=300)


# ------------------------------------------------------------------------ the registry

def test_registry_has_every_source_file_once():
    paths = [e.path for e in fetch.REGISTRY]
    assert len(paths) == len(set(paths))
    assert set(paths) == sources.FILES
    assert {e.path for e in fetch.REGISTRY if not e.downloads} == HAND_MADE
    for entry in fetch.REGISTRY:
        assert entry.convert in fetch.CONVERTERS
        assert entry.check in ("bytes", "json")
        assert (entry.convert == "mirror") == (not entry.downloads) == bool(entry.why_mirror)


def test_pinned_checksums_are_those_of_the_shared_data():
    for entry in fetch.REGISTRY:
        assert entry.checksum_of(SHARED / entry.path) == entry.checksum, entry.path


def test_upstream_mirror_maps_host_and_path():
    url = "https://raw.githubusercontent.com/IBM/commonsense-rl/abc/games/twc/easy/train/entities.txt"
    assert fetch.upstream_url(url, None) == url
    assert fetch.upstream_url(url, "http://127.0.0.1:8000/up/") == (
        "http://127.0.0.1:8000/up/raw.githubusercontent.com/IBM/commonsense-rl/abc/games/twc/easy/train/entities.txt")


# ------------------------------------------------------------------------ fetching

def test_fetch_makes_every_file_as_the_shared_data_has_it(fetched, mirror):
    dest, report = fetched
    assert [r.action for r in report.results] == ["fetched"] * len(fetch.REGISTRY)
    assert mirror["aloof_duplicates"] > 0  # the archive's responses overlap, as the real ones do
    for entry in fetch.REGISTRY:
        made, shared = dest / entry.path, SHARED / entry.path
        assert entry.checksum_of(made) == entry.checksum, entry.path
        if entry.check == "bytes":
            assert made.read_bytes() == shared.read_bytes(), entry.path
        else:
            assert fetch.canonical_json(shared_json(entry.path)) == fetch.canonical_json(
                json.loads(gzip.decompress(made.read_bytes()) if made.name.endswith(".gz") else made.read_bytes())
            ), entry.path
    assert not [p for p in dest.iterdir() if p.name.startswith(".keqa-fetch-")]  # the work folder is gone


def test_a_second_fetch_skips_everything(fetched, mirror):
    dest, _ = fetched
    before = {p: p.stat().st_mtime_ns for p in files_under(dest)}
    report = fetch.fetch(dest, mirror=mirror["data"], upstream_mirror=mirror["upstream"], progress=False,
                         registry=with_wheel_sha256(mirror["wheel_sha256"]))
    assert {r.action for r in report.results} == {"skipped"}
    assert {p: p.stat().st_mtime_ns for p in files_under(dest)} == before


def test_a_file_that_fails_its_checksum_is_replaced(mirror, tmp_path):
    target = tmp_path / "conceptnet/cn100k/test.txt"
    target.parent.mkdir(parents=True)
    target.write_text("UsedFor\tknife\tcut food\n")
    report = fetch.fetch(tmp_path, only=["conceptnet/cn100k/test.txt"], upstream_mirror=mirror["upstream"],
                         progress=False)
    assert [r.action for r in report.results] == ["fetched"]
    assert target.read_bytes() == (SHARED / "conceptnet/cn100k/test.txt").read_bytes()


def test_a_corrupted_mirror_file_fails_its_checksum_and_keeps_nothing(mirror, tmp_path):
    with pytest.raises(KeqaError, match=r"conceptnet/thor_type_aliases.tsv made from .* fails its checksum"):
        fetch.fetch(tmp_path, only=["conceptnet/thor_type_aliases.tsv"], mirror=mirror["corrupt"], progress=False)
    assert files_under(tmp_path) == []


def test_a_pickle_that_names_a_class_is_refused(mirror, tmp_path):
    with pytest.raises(KeqaError, match=r"cannot make ai2thor/rearrange2022_val.json.gz .*collections.OrderedDict"):
        fetch.fetch(tmp_path, only=["ai2thor/rearrange2022_val"], upstream_mirror=mirror["evil"], progress=False)
    assert files_under(tmp_path) == []


def test_without_a_mirror_the_hand_made_files_are_named(tmp_path):
    report = fetch.fetch(tmp_path, only=["conceptnet/coverage_by_type.tsv", "ai2thor/ithor_object_types_summary"],
                         progress=False)
    assert [(r.path, r.action) for r in report.results] == [
        ("conceptnet/coverage_by_type.tsv", "needs a mirror"),
        ("ai2thor/ithor_object_types_summary.json", "needs a mirror")]
    assert all("keqa workplace" in r.detail for r in report.results)
    assert files_under(tmp_path) == []


def test_an_unreachable_host_names_the_file_and_url(tmp_path):
    port = closed_port()
    with pytest.raises(KeqaError, match=rf"cannot fetch conceptnet/cn100k/test.txt: http://127.0.0.1:{port}/"
                                        r"raw.githubusercontent.com/\S+/test.txt is unreachable"):
        fetch.fetch(tmp_path, only=["conceptnet/cn100k/test"], upstream_mirror=f"http://127.0.0.1:{port}",
                    progress=False)
    assert files_under(tmp_path) == []


def test_the_default_destination_is_the_cache_data_file_looks_in(mirror, tmp_path, monkeypatch):
    # The checkout's ../shared/data is always beside this checkout, so data_file would find that first;
    # what is checked here is that fetch fills fetched_data_dir(), the folder data_file falls back on.
    monkeypatch.setenv("KEQA_CACHE_DIR", str(tmp_path / "cache"))
    assert sources.fetched_data_dir() == (tmp_path / "cache" / "data").resolve()
    report = fetch.fetch(only=["conceptnet/cn100k/valid.txt"], upstream_mirror=mirror["upstream"], progress=False)
    made = sources.fetched_data_dir() / "conceptnet/cn100k/valid.txt"
    assert report.dest == sources.fetched_data_dir()
    assert made.read_bytes() == (SHARED / "conceptnet/cn100k/valid.txt").read_bytes()
    monkeypatch.setenv("KEQA_DATA_DIR", str(sources.fetched_data_dir()))
    assert sources.data_file("conceptnet/cn100k/valid.txt") == made


# ------------------------------------------------------------------------ the command line

def test_cli_fetches_the_conceptnet_files(mirror, tmp_path):
    dest = tmp_path / "data"
    run = keqa("data", "fetch", "--only", "conceptnet", "--dest", str(dest), "--mirror", mirror["data"],
               "--upstream-mirror", mirror["upstream"], "--quiet", tmp_path=tmp_path)
    assert run.returncode == 0, run.stderr
    conceptnet = sorted(f for f in sources.FILES if f.startswith("conceptnet/"))
    for relative in conceptnet:
        assert (dest / relative).read_bytes() == (SHARED / relative).read_bytes(), relative
        assert re.search(rf"fetched\s+{re.escape(relative)}", run.stdout), run.stdout
    assert f"{len(conceptnet)} fetched and verified, 0 already there" in run.stdout


def test_cli_refuses_a_wheel_that_is_not_the_published_one(mirror, tmp_path):
    run = keqa("data", "fetch", "--only", "ai2thor/procthor_receptacles.json", "--dest", str(tmp_path / "data"),
               "--upstream-mirror", mirror["upstream"], "-q", tmp_path=tmp_path)
    assert run.returncode == 1
    assert "does not match its published sha256" in run.stderr and "Traceback" not in run.stderr
    assert files_under(tmp_path / "data") == []


def test_cli_unreachable_mirror_is_a_clear_error(tmp_path):
    port = closed_port()
    run = keqa("data", "fetch", "--only", "conceptnet/thor_type_aliases.tsv", "--dest", str(tmp_path / "data"),
               "--mirror", f"http://127.0.0.1:{port}/data", "-q", tmp_path=tmp_path)
    assert run.returncode == 1
    assert (f"error: cannot fetch conceptnet/thor_type_aliases.tsv: http://127.0.0.1:{port}/data/conceptnet/"
            "thor_type_aliases.tsv is unreachable") in run.stderr
    assert "Traceback" not in run.stderr
    assert files_under(tmp_path / "data") == []


def test_cli_without_a_mirror_exits_4_naming_the_hand_made_files(tmp_path):
    run = keqa("data", "fetch", "--only", "ai2thor/ai2thor_receptacle", "--dest", str(tmp_path / "data"),
               tmp_path=tmp_path)
    assert run.returncode == 4
    assert "can only come from a data mirror: ai2thor/ai2thor_receptacle_restrictions.json" in run.stderr
    assert "--mirror" in run.stderr


def test_cli_help_names_the_options(tmp_path):
    run = keqa("data", "fetch", "--help", tmp_path=tmp_path)
    assert run.returncode == 0
    for option in ("--only", "--dest", "--mirror", "--upstream-mirror"):
        assert option in run.stdout
