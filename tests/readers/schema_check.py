#!/usr/bin/env python3
"""The JSON Schemas checked by a validator no one here wrote (issue 17): Python's
`jsonschema` (Draft 2020-12), on files read by a YAML 1.1 reader (PyYAML) and a YAML 1.2
reader (ruamel.yaml).

1. `prox-mc schema` and `prox-mc schema --tune` are the shipped
   campaigns/campaign.schema.json and campaigns/tune.schema.json, and are valid schemas.
2. Every shipped campaigns/*.yaml is valid against its schema (a tune file has `base`)
   under both readers, and names that schema on its first line for editors
   (`# yaml-language-server: $schema=...`).
3. Every corpus file (tests/corpus/, each refused by `prox-mc check`) is classified in
   schema_corpus.tsv beside this file, and the classification holds:
   - `refused`: under each reader, the reader refuses it or the schema refuses it at the
     JSON path of the third column (or below it), so it is refused for the right reason;
   - `reader`: both YAML readers refuse it, before any schema;
   - `beyond`: the schema accepts it under at least one reader; the reason column says why
     a JSON Schema cannot state that rule. If the schema starts refusing it, the row must
     move to `refused`, so the list stays honest;
   - `skip`: not loaded here (the reason says why).

    python3 tests/readers/schema_check.py PROX_MC_BINARY

`.ci/run` installs jsonschema, PyYAML and ruamel.yaml when missing and runs this after
`cargo test`.
"""
import io
import json
import os
import subprocess
import sys

import jsonschema
import yaml
from ruamel.yaml import YAML

binary = sys.argv[1]
here = os.path.dirname(os.path.abspath(__file__))
repo = os.path.dirname(os.path.dirname(here))
campaigns = os.path.join(repo, "campaigns")
failures = []

schemas = {}
for kind, args in [("campaign", []), ("tune", ["--tune"])]:
    printed = subprocess.run([binary, "schema", *args], capture_output=True, text=True, check=True).stdout
    shipped = open(os.path.join(campaigns, f"{kind}.schema.json")).read()
    if printed != shipped:
        failures.append(f"campaigns/{kind}.schema.json differs from `prox-mc schema {' '.join(args)}`")
    schema = json.loads(printed)
    jsonschema.Draft202012Validator.check_schema(schema)
    schemas[kind] = jsonschema.Draft202012Validator(schema)


def read_pyyaml(text):
    return yaml.safe_load(text)


def read_ruamel(text):
    # typ="safe" with pure=True is ruamel's YAML 1.2 reader; plain Python containers.
    return YAML(typ="safe", pure=True).load(io.StringIO(text))


readers = [("PyYAML (YAML 1.1)", read_pyyaml), ("ruamel.yaml (YAML 1.2)", read_ruamel)]


def kind_of(doc):
    return "tune" if isinstance(doc, dict) and "base" in doc else "campaign"


def errors(doc, kind):
    return sorted((e.json_path, e.message) for e in schemas[kind].iter_errors(doc))


# 2. The shipped files.
shipped = sorted(f for f in os.listdir(campaigns) if f.endswith(".yaml"))
assert len(shipped) >= 8, shipped
for name in shipped:
    text = open(os.path.join(campaigns, name)).read()
    kinds = set()
    for reader, read in readers:
        doc = read(text)
        kind = kind_of(doc)
        kinds.add(kind)
        errs = errors(doc, kind)
        if errs:
            failures.append(f"campaigns/{name} read by {reader} fails the {kind} schema: {errs[:3]}")
    expected = f"# yaml-language-server: $schema={kinds.pop()}.schema.json"
    if text.splitlines()[0] != expected:
        failures.append(f"campaigns/{name}: the first line must be `{expected}`")
print(f"{len(shipped)} shipped files valid under both readers")

# 3. The corpus.
corpus = os.path.join(repo, "tests/corpus")
table = {}
for line in open(os.path.join(here, "schema_corpus.tsv")):
    if line.startswith("#") or not line.strip():
        continue
    file, expect, reason = line.rstrip("\n").split("\t")
    assert expect in ("refused", "reader", "beyond", "skip"), line
    table[file] = (expect, reason)
listed = sorted(f for f in os.listdir(corpus) if f != "expected.tsv")
for f in listed:
    if f not in table:
        failures.append(f"tests/corpus/{f} is not classified in tests/readers/schema_corpus.tsv")
for f in table:
    if f not in listed:
        failures.append(f"schema_corpus.tsv lists {f}, which tests/corpus/ does not have")

counts = {}
for f, (expect, reason) in sorted(table.items()):
    if f not in listed or expect == "skip":
        counts[expect] = counts.get(expect, 0) + 1
        continue
    raw = open(os.path.join(corpus, f), "rb").read()
    outcomes = []
    for reader, read in readers:
        try:
            doc = read(raw.decode("utf-8"))
        except Exception as e:  # the reader refuses the file
            outcomes.append(("reader", type(e).__name__))
            continue
        kind = kind_of(doc)
        errs = errors(doc, kind)
        at = [m for path, m in errs if path == reason or path.startswith(reason + ".") or path.startswith(reason + "[")]
        if not errs:
            outcomes.append(("accepted", None))
        elif expect == "refused" and not at:
            outcomes.append(("elsewhere", errs[:2]))
        else:
            outcomes.append(("schema", errs[0]))
    accepted = [r for (r, _), (o, _) in zip(readers, outcomes) if o == "accepted"]
    elsewhere = [(r, d) for (r, _), (o, d) in zip(readers, outcomes) if o == "elsewhere"]
    if elsewhere:
        failures.append(f"tests/corpus/{f} should be refused at {reason}, but the schema's errors are elsewhere: {elsewhere}")
    if expect == "refused" and accepted:
        failures.append(f"tests/corpus/{f} should be refused by the schema but {' and '.join(accepted)} read it and the schema accepts it")
    if expect == "reader" and any(o != "reader" for o, _ in outcomes):
        failures.append(f"tests/corpus/{f} should be refused by both YAML readers: {outcomes}")
    if expect == "beyond" and not accepted:
        failures.append(f"tests/corpus/{f} is now refused ({outcomes}); move it to `refused` in schema_corpus.tsv")
    counts[expect] = counts.get(expect, 0) + 1

print("corpus: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
if failures:
    print("\n".join(failures), file=sys.stderr)
    sys.exit(1)
print("schema check passed (jsonschema", __import__("importlib.metadata").metadata.version("jsonschema") + ")")
