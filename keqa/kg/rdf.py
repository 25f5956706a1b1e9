"""The knowledge graph as RDF (N-Triples, Turtle, JSON-LD), through rdflib.

Entities and relations keep their ConceptNet identities as IRIs (http://conceptnet.io/c/en/knife,
http://conceptnet.io/r/UsedFor); object categories are keqa IRIs with rdfs:label and keqa:denotes.
Importing a file runs it through the same pipeline as the ConceptNet subsets, so exporting,
importing and exporting again gives the same triples. Edge weights and sources stay in the
database: plain triples cannot carry them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

from keqa.errors import BadInput, DataMissing
from keqa.kg.conceptnet import RawEdge, relation_uri

CONCEPTNET = "http://conceptnet.io"
KEQA = "https://w3id.org/keqa/"
FORMATS = {"nt": "nt", "ntriples": "nt", "ttl": "turtle", "turtle": "turtle", "jsonld": "json-ld",
           "json-ld": "json-ld", "json": "json-ld"}


def rdf_format(path: Path, name: str | None = None) -> str:
    key = (name or path.suffix.lstrip(".")).lower()
    if key not in FORMATS:
        raise BadInput(f"unknown RDF format {key!r}", hint="use nt, ttl or jsonld (or a file ending so)")
    return FORMATS[key]


def build_graph(conn, graph: str = "restricted"):
    import rdflib
    from rdflib.namespace import RDF, RDFS

    if graph not in ("restricted", "all"):
        raise BadInput(f"unknown graph {graph!r}", hint="restricted (the K-EQA graph) or all")
    g = rdflib.Graph()
    keqa = rdflib.Namespace(KEQA)
    g.bind("keqa", keqa)
    g.bind("cn", rdflib.Namespace(f"{CONCEPTNET}/c/en/"))
    g.bind("cnr", rdflib.Namespace(f"{CONCEPTNET}/r/"))
    where = "WHERE e.restricted" if graph == "restricted" else ""
    cur = conn.execute(f"SELECT e.head, e.relation, e.tail FROM keqa.kg_edges e {where} ORDER BY e.edge_id")
    entities = set()
    for head, relation, tail in cur:
        g.add((rdflib.URIRef(CONCEPTNET + head), rdflib.URIRef(CONCEPTNET + relation),
               rdflib.URIRef(CONCEPTNET + tail)))
        entities.update((head, tail))
    for entity, label in conn.execute("SELECT entity, label FROM keqa.kg_entities"):
        if entity in entities:
            g.add((rdflib.URIRef(CONCEPTNET + entity), RDFS.label, rdflib.Literal(label, lang="en")))
    for category, label, entity in conn.execute(
            "SELECT c.category, c.label, c.entity FROM keqa.object_categories c ORDER BY 1"):
        node = keqa[f"category/{category}"]
        g.add((node, RDF.type, keqa.ObjectCategory))
        g.add((node, RDFS.label, rdflib.Literal(label, lang="en")))
        if entity in entities:  # a type whose entity has no edge in this graph denotes nothing in it
            g.add((node, keqa.denotes, rdflib.URIRef(CONCEPTNET + entity)))
    return g


def export(conn, path: Path, fmt: str | None = None, graph: str = "restricted") -> int:
    """Write the graph to ``path``; returns the number of triples."""
    g = build_graph(conn, graph)
    g.serialize(destination=str(path), format=rdf_format(path, fmt), encoding="utf-8")
    return len(g)


def read_edges(path: Path, fmt: str | None = None) -> Iterator[RawEdge]:
    """The ConceptNet edges of an RDF file (other triples, labels and categories, are derived)."""
    import rdflib

    if not path.is_file():
        raise DataMissing(f"RDF file {path} not found")
    g = rdflib.Graph()
    try:
        g.parse(str(path), format=rdf_format(path, fmt))
    except Exception as err:  # rdflib raises many parser-specific types
        raise BadInput(f"cannot parse {path} as RDF: {err}") from None
    concept, rel = f"{CONCEPTNET}/c/en/", f"{CONCEPTNET}/r/"
    for s, p, o in g:
        s, p, o = str(s), str(p), str(o)
        if s.startswith(concept) and o.startswith(concept) and p.startswith(rel):
            relation = relation_uri(p[len(CONCEPTNET):])
            if relation:
                yield RawEdge(s[len(CONCEPTNET):], relation, o[len(CONCEPTNET):], "rdf")
